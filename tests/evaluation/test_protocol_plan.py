"""The protocol's streams and the prefix-sharing runs that produce them."""

import pytest

from continual_slam.evaluation.protocol.plan import (
    PlannedRun,
    plan_runs,
    protocol_streams,
    states_no_longer_needed,
)

ENVIRONMENT = {"k1": "kitti", "k2": "kitti", "r1": "robotcar", "r2": "robotcar"}


def _paper_streams():
    return protocol_streams("c", ["k1", "r1"], ["k1", "r1", "k2", "r2"], ENVIRONMENT)


def test_the_paper_protocol_needs_the_eight_streams_of_table_3():
    streams = _paper_streams()
    assert streams.table_streams == [
        (("c", "k1"), "AQ"),
        (("c", "r1"), "AQ"),
        (("c", "r1", "k1"), "AQ"),
        (("c", "k1", "r1"), "AQ"),
        (("c", "k1", "r1", "k2"), "RQ"),
        (("c", "k1", "r1", "k2", "r2"), "RQ"),
        (("c", "k1", "k2"), "RQ reference"),
        (("c", "k1", "r1", "r2"), "RQ reference"),
    ]


def test_runs_end_at_branch_points_and_continue_from_the_parents_state():
    runs = plan_runs(stream for stream, _ in _paper_streams().table_streams)
    assert runs == [
        PlannedRun(("c",), ("k1",)),
        PlannedRun(("c",), ("r1", "k1")),
        PlannedRun(("c", "k1"), ("r1",)),
        PlannedRun(("c", "k1"), ("k2",)),
        PlannedRun(("c", "k1", "r1"), ("k2", "r2")),
        PlannedRun(("c", "k1", "r1"), ("r2",)),
    ]
    # 8 scene deployments instead of 2 + 2 + 3 + 3 + 4 + 5 + 3 + 4 = 26 without sharing
    assert sum(len(run.scenes) for run in runs) == 8
    ends = [run.end for run in runs]
    for i, run in enumerate(runs):
        assert run.is_fresh == (run.start == ("c",))
        if not run.is_fresh:  # the state it starts from is saved by an earlier run
            assert run.start in ends[:i]
    produced = [stream for run in runs for stream in run.streams]
    assert len(produced) == len(set(produced)) == 8
    assert runs[4].name == "k1-r1-k2-r2" and runs[4].streams[0] == ("c", "k1", "r1", "k2")


def test_a_state_is_no_longer_needed_once_every_run_continuing_from_it_has_finished():
    runs = plan_runs(stream for stream, _ in _paper_streams().table_streams)
    finished, pruned = set(), []
    for run in runs:  # in the plan's order, as the protocol runs them
        finished.add(run.end)
        pruned.append(sorted(set(states_no_longer_needed(runs, finished)) - set(sum(pruned, []))))
    assert pruned == [
        [],  # c -> k1: two runs continue from it
        [("c", "r1", "k1")],  # a leaf: nothing continues from it
        [],  # c -> k1 -> r1: two runs continue from it
        [("c", "k1"), ("c", "k1", "k2")],  # c -> k1's second child is done
        [("c", "k1", "r1", "k2", "r2")],
        [("c", "k1", "r1"), ("c", "k1", "r1", "r2")],
    ]
    # a run still pending keeps its parent's state, whatever else has finished
    others = {run.end for run in runs} - {("c", "k1", "r1", "r2")}
    assert ("c", "k1", "r1") not in states_no_longer_needed(runs, others)


def test_a_stream_that_is_a_prefix_of_another_is_produced_on_the_way():
    runs = plan_runs([("c", "a", "b", "a"), ("c", "a"), ("c", "a", "b")])
    assert runs == [PlannedRun(("c",), ("a", "b", "a"))]
    assert plan_runs([]) == []


def test_streams_with_different_starts_are_refused():
    with pytest.raises(ValueError, match="same pre-training data"):
        plan_runs([("c", "k1"), ("x", "k1")])
    with pytest.raises(ValueError, match="at least one scene"):
        plan_runs([("c",)])


def test_bad_scene_choices_are_refused():
    with pytest.raises(ValueError, match="one scene per environment"):
        protocol_streams("c", ["k1", "k2"], ["k1", "r1", "k2"], ENVIRONMENT)
    with pytest.raises(ValueError, match="no RQ pair"):
        protocol_streams("c", ["k1", "r1"], ["k1", "k2", "r1"], ENVIRONMENT)
