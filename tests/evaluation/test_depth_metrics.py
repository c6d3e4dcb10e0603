import json
import math

import numpy as np
import pytest
import torch

from continual_slam.evaluation.depth_metrics import (
    DEPTH_ERROR_NAMES,
    DepthScore,
    score_depth,
    summarise_depth_scores,
)

#: (4, 6) ground truth in metres, inside the default limits even when scaled by 0.5 or 2
GT_M = np.linspace(2.0, 30.0, 24).reshape(4, 6)
PERFECT = {"abs_rel": 0, "sq_rel": 0, "rmse": 0, "rmse_log": 0, "a1": 1, "a2": 1, "a3": 1}


def assert_errors(errors, expected):
    assert set(errors) == set(DEPTH_ERROR_NAMES)
    for name in DEPTH_ERROR_NAMES:
        assert errors[name] == pytest.approx(expected[name], abs=1e-12), name


def test_identical_maps_are_perfect():
    score = score_depth(GT_M.copy(), GT_M)
    assert_errors(score.metric, PERFECT)
    assert_errors(score.median_scaled, PERFECT)
    assert score.scale_factor == pytest.approx(1.0) and score.valid_pixels == GT_M.size


@pytest.mark.parametrize(
    ("s", "within"),
    [(1.1, (1, 1, 1)), (1.3, (0, 1, 1)), (0.7, (0, 1, 1)), (1.9, (0, 0, 1)), (2.0, (0, 0, 0))],
)
def test_scaled_prediction_has_the_analytic_errors(s, within):
    score = score_depth(torch.as_tensor(s * GT_M)[None], GT_M)  # (1, H, W) tensors are accepted
    expected = {
        "abs_rel": abs(s - 1),
        "sq_rel": (s - 1) ** 2 * GT_M.mean(),
        "rmse": abs(s - 1) * math.sqrt((GT_M**2).mean()),
        "rmse_log": abs(math.log(s)),
        "a1": within[0],
        "a2": within[1],
        "a3": within[2],
    }
    assert_errors(score.metric, expected)
    assert_errors(score.median_scaled, PERFECT)
    assert score.scale_factor == pytest.approx(1 / s)


def test_invalid_ground_truth_pixels_are_ignored():
    gt = GT_M.copy()
    gt[0, :5] = [np.inf, np.nan, 0.0, 90.0, 1e-4]  # sky, none, none, too far, too near
    pred = 1.2 * GT_M
    other = pred.copy()
    other[0, :5] = [1.0, 500.0, -3.0, np.nan, 0.0]
    score, other_score = score_depth(pred, gt), score_depth(other, gt)
    assert score == other_score and score.valid_pixels == GT_M.size - 5
    assert score.metric["abs_rel"] == pytest.approx(0.2)


def test_prediction_is_clamped_but_median_scaling_sees_it_unclamped():
    gt = np.ones((3, 4))
    score = score_depth(np.full((3, 4), 200.0), gt)
    assert score.metric["abs_rel"] == pytest.approx(79.0)  # clamped to 80 m
    assert score.scale_factor == pytest.approx(1 / 200)
    assert_errors(score.median_scaled, PERFECT)
    near = score_depth(np.full((3, 4), 0.1), gt, min_depth_m=0.5)
    assert near.metric["abs_rel"] == pytest.approx(0.5)  # clamped to 0.5 m


def test_a_prediction_of_another_size_is_resized():
    half = score_depth(np.full((2, 3), 7.0), GT_M)
    full = score_depth(np.full((4, 6), 7.0), GT_M)
    for name in DEPTH_ERROR_NAMES:
        assert half.metric[name] == pytest.approx(full.metric[name])
    assert half.scale_factor == pytest.approx(full.scale_factor)


def test_no_valid_pixel_gives_none():
    gt = np.array([[np.nan, np.inf], [0.0, 100.0]])
    assert score_depth(np.ones((2, 2)), gt) is None


@pytest.mark.parametrize(
    ("pred", "gt", "limits", "message"),
    [
        (np.ones((2, 3, 4)), np.ones((3, 4)), {}, r"pred_m must be \(H, W\) or \(1, H, W\)"),
        (np.ones((3, 4)), np.ones(4), {}, r"gt_m must be .*got shape \(4,\)"),
        (np.ones((3, 4)), np.ones((3, 4)), {"min_depth_m": 5.0, "max_depth_m": 5.0}, "limits"),
        (np.ones((3, 4)), np.ones((3, 4)), {"min_depth_m": 0.0}, "limits"),
    ],
)
def test_bad_shapes_and_limits_are_refused(pred, gt, limits, message):
    with pytest.raises(ValueError, match=message):
        score_depth(pred, gt, **limits)


def _score(value: float, scale_factor: float) -> DepthScore:
    errors = dict.fromkeys(DEPTH_ERROR_NAMES, value)
    return DepthScore(errors, {k: v / 10 for k, v in errors.items()}, scale_factor, 12)


def test_summary_averages_over_images():
    summary = summarise_depth_scores([_score(1.0, 1.0), _score(3.0, 3.0)])
    for name in DEPTH_ERROR_NAMES:
        assert summary[f"depth_{name}"] == pytest.approx(2.0)
        assert summary[f"depth_median_scaled_{name}"] == pytest.approx(0.2)
    assert summary["depth_scale_factor_mean"] == pytest.approx(2.0)
    assert summary["depth_scale_factor_std"] == pytest.approx(1.0)  # population std
    assert summary["depth_frames_scored"] == 2
    assert summarise_depth_scores([_score(1.0, 4.0)])["depth_scale_factor_std"] == 0.0
    json.dumps(summary)


def test_summary_of_no_scores_has_the_same_keys_with_none():
    empty = summarise_depth_scores([])
    assert empty.keys() == summarise_depth_scores([_score(1.0, 1.0)]).keys()
    assert empty.pop("depth_frames_scored") == 0
    assert set(empty.values()) == {None}
