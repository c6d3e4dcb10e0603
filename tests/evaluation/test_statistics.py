"""Statistics over replicates on known answers."""

import math

import pytest

from continual_slam.evaluation.statistics import (
    confidence_interval,
    mean,
    paired_difference,
    sample_std,
    summarize,
    t_quantile,
)


@pytest.mark.parametrize(
    ("dof", "expected"), [(1, 12.706), (2, 4.303), (4, 2.776), (9, 2.262), (30, 2.042)]
)
def test_t_quantiles_are_the_tabulated_two_sided_95_percent_values(dof, expected):
    assert t_quantile(0.975, dof) == pytest.approx(expected, abs=5e-4)


def test_mean_and_sample_std_leave_out_missing_values():
    assert mean([1.0, 2.0, None, 6.0]) == pytest.approx(3.0)
    assert sample_std([1.0, 2.0, None, 6.0]) == pytest.approx(math.sqrt(7.0))  # (4+1+9)/2
    assert mean([None]) is None and sample_std([5.0]) is None


def test_the_interval_is_mean_plus_minus_t_s_over_root_n():
    low, high = confidence_interval([1.0, 2.0, 6.0])
    half = 4.302653 * math.sqrt(7.0) / math.sqrt(3.0)
    assert (low, high) == pytest.approx((3.0 - half, 3.0 + half), rel=1e-6)
    assert confidence_interval([2.0]) is None
    summary = summarize([2.0, 4.0])
    assert (summary.n, summary.mean, summary.std) == (2, 3.0, pytest.approx(math.sqrt(2.0)))
    assert summary.ci95 == pytest.approx((3.0 - 12.7062 * 1.0, 3.0 + 12.7062 * 1.0), rel=1e-4)


def test_paired_differences_count_where_the_first_is_better():
    paired = paired_difference([0.8, 0.5, 0.9, None], [0.7, 0.6, 0.6, 0.1])
    assert paired.differences == pytest.approx([0.1, -0.1, 0.3])
    assert paired.a_better == 2 and paired.summary.n == 3
    assert paired.summary.mean == pytest.approx(0.1)
    lower_better = paired_difference([1.0, 2.0], [2.0, 1.0], higher_is_better=False)
    assert lower_better.a_better == 1
    with pytest.raises(ValueError, match="equal lengths"):
        paired_difference([1.0], [1.0, 2.0])
