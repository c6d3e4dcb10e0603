"""AQ and RQ: hand-computed answers and the paper's own Tables 2, 3 and 4."""

import pytest

from continual_slam.evaluation.continual_metrics import (
    adaptation_quality,
    adaptation_streams,
    continual_scores,
    remap_r_err,
    remap_t_err,
    retention_pairs,
    retention_quality,
)

ENVIRONMENT = {"c": "cityscapes", "k1": "kitti", "k2": "kitti", "r1": "robotcar", "r2": "robotcar"}
AQ_STREAMS = [("c", "k1"), ("c", "r1"), ("c", "r1", "k1"), ("c", "k1", "r1")]
RQ_STREAMS = [("c", "k1", "r1", "k2"), ("c", "k1", "r1", "k2", "r2"), ("c", "k1", "k2")]
RQ_STREAMS += [("c", "k1", "r1", "r2")]

# Table 2 of the paper: (t_err %, r_err deg/100 m) per strategy, rows in the order
# AQ_STREAMS then RQ_STREAMS.
TABLE_3 = {
    "expert": [(2.50, 0.37), (28.94, 5.63), (3.66, 0.73), (32.56, 6.08)]
    + [(45.20, 5.62), (15.91, 4.93), (15.82, 2.50), (14.89, 4.62)],
    "general": [(7.21, 1.26), (29.05, 5.49), (14.14, 1.79), (34.79, 6.64)]
    + [(8.48, 1.79), (16.02, 4.98), (9.37, 2.21), (12.24, 4.38)],
    "cl_slam": [(2.50, 0.37), (28.94, 5.63), (3.24, 0.54), (30.13, 5.87)]
    + [(4.85, 1.59), (20.50, 4.77), (7.48, 1.63), (16.41, 4.58)],
}
# Tables 3 and 4 as printed: AQ_trans, AQ_rot, RQ_trans x 1e3, RQ_rot x 1e3.
PRINTED = {
    "expert": (0.831, 0.982, -152.0, -9.5),
    "general": (0.787, 0.979, -14.4, -0.5),
    "cl_slam": (0.848, 0.983, -7.3, -0.4),
}


def _within_printed_precision(value, printed, decimals):
    return abs(value - printed) <= 0.5 * 10.0**-decimals + 1e-9


def test_remapping_clamps_translation_and_scales_rotation():
    assert remap_t_err(0.0) == 1.0 and remap_t_err(25.0) == 0.75
    assert remap_t_err(100.0) == 0.0 and remap_t_err(170.76) == 0.0
    assert remap_r_err(0.0) == 1.0 and remap_r_err(18.0) == pytest.approx(0.9)
    assert remap_r_err(360.0) == -1.0  # not clamped in the paper


def test_adaptation_streams_are_the_papers_set():
    # D = {p -> a, p -> b, p -> a -> b, p -> b -> a} (Table 2 lists the same rows grouped by scene).
    assert adaptation_streams("c", ["k1", "r1"]) == [
        ("c", "k1"),
        ("c", "r1"),
        ("c", "k1", "r1"),
        ("c", "r1", "k1"),
    ]
    assert set(adaptation_streams("c", ["k1", "r1"])) == set(AQ_STREAMS)
    three = adaptation_streams("p", ["a", "b", "x"])
    assert len(three) == 3 + 6 + 6 and len(set(three)) == 15
    assert all(stream[0] == "p" for stream in three)


def test_retention_pairs_are_the_papers_set():
    pairs = retention_pairs(("c", "k1", "r1", "k2", "r2"), ENVIRONMENT)
    assert pairs == [
        (("c", "k1", "r1", "k2"), ("c", "k1", "k2")),
        (("c", "k1", "r1", "k2", "r2"), ("c", "k1", "r1", "r2")),
    ]


def test_retention_pairs_drop_every_scene_since_the_last_visit():
    environment = {"p": "P", "a1": "A", "a2": "A", "b1": "B", "x1": "X"}
    assert retention_pairs(("p", "a1", "b1", "x1", "a2"), environment) == [
        (("p", "a1", "b1", "x1", "a2"), ("p", "a1", "a2"))
    ]
    # Same environment back to back, or the pre-training environment again: no pair.
    assert retention_pairs(("p", "a1", "a2", "b1"), environment) == []
    assert retention_pairs(("a1", "b1", "a2"), environment) == []


def test_aq_and_rq_of_hand_computed_numbers():
    metric = {("p", "a"): 0.9, ("p", "b"): 0.5, ("p", "a", "b"): 0.4, ("p", "b", "a"): 0.8}
    assert adaptation_quality(metric, metric) == pytest.approx(0.65)
    metric = {("p", "a", "b", "a"): 0.7, ("p", "a", "a"): 0.8, ("q",): 0.2, ("q", "r"): 0.6}
    pairs = [(("p", "a", "b", "a"), ("p", "a", "a")), (("q", "r"), ("q",))]
    assert retention_quality(metric, pairs) == pytest.approx((-0.1 + 0.4) / 2)
    with pytest.raises(ValueError, match="no result for the stream p -> b"):
        adaptation_quality(metric, [("p", "b")])
    with pytest.raises(ValueError, match="at least one"):
        retention_quality(metric, [])


@pytest.mark.parametrize("strategy", sorted(TABLE_3))
def test_reproduces_the_papers_aq_and_rq_from_its_table_3(strategy):
    errors = dict(zip(AQ_STREAMS + RQ_STREAMS, TABLE_3[strategy], strict=True))
    pairs = retention_pairs(("c", "k1", "r1", "k2", "r2"), ENVIRONMENT)
    scores = continual_scores(errors, adaptation_streams("c", ["k1", "r1"]), pairs)
    aq_trans, aq_rot, rq_trans, rq_rot = PRINTED[strategy]
    if strategy == "cl_slam":
        # The paper prints 0.848, but its Table 2 gives (0.975 + 0.7106 + 0.9676 + 0.6987) / 4.
        assert scores["aq_trans"] == pytest.approx(0.837975, abs=1e-9)
    else:
        assert _within_printed_precision(scores["aq_trans"], aq_trans, 3)
    assert _within_printed_precision(scores["aq_rot"], aq_rot, 3)
    assert _within_printed_precision(scores["rq_trans"] * 1e3, rq_trans, 1)
    assert _within_printed_precision(scores["rq_rot"] * 1e3, rq_rot, 1)


def test_reproduces_the_aq_of_the_fixed_baseline():
    # B_fixed never adapts, so a stream's result depends on its last scene only: Table 2 lists
    # c -> k1 and c -> r1 and leaves the rest blank. Table 3 prints AQ 0.000 and 0.890.
    errors = {("c", "k1"): (130.74, 26.35), ("c", "r1"): (170.76, 13.37)}
    errors[("c", "r1", "k1")] = errors[("c", "k1")]
    errors[("c", "k1", "r1")] = errors[("c", "r1")]
    t_hat = {stream: remap_t_err(t) for stream, (t, _) in errors.items()}
    r_hat = {stream: remap_r_err(r) for stream, (_, r) in errors.items()}
    assert adaptation_quality(t_hat, AQ_STREAMS) == 0.0
    assert _within_printed_precision(adaptation_quality(r_hat, AQ_STREAMS), 0.890, 3)
