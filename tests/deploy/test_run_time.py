"""The time a run's calls cover: overlaps once, gaps not at all."""

import pytest

from continual_slam.deploy.run_time import call_span, covered_seconds


def test_a_call_record_is_the_span_that_ends_at_its_end():
    assert call_span({"ended_unix": 100.0, "seconds": 30.0}) == (70.0, 100.0)


@pytest.mark.parametrize(
    ("spans", "covered"),
    [
        ([], 0.0),
        ([(0.0, 10.0), (20.0, 25.0)], 15.0),  # apart (calls in two sessions): the sum
        ([(0.0, 10.0), (5.0, 12.0)], 12.0),  # two parallel jobs overlapping: once
        ([(0.0, 10.0), (2.0, 3.0)], 10.0),  # inside another
        ([(5.0, 12.0), (0.0, 10.0), (10.0, 11.0)], 12.0),  # in any order, touching
    ],
)
def test_covered_seconds_is_the_length_of_the_union(spans, covered):
    assert covered_seconds(spans) == pytest.approx(covered)
