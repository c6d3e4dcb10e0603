"""Errors of a deployed scene with the protocol's segment lengths, from a run's files."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from continual_slam.evaluation.kitti_metric import SEGMENT_LENGTHS_M, kitti_errors
from continual_slam.evaluation.protocol.measure import relative_step_errors_percent, scene_errors
from continual_slam.evaluation.trajectory_io import format_kitti_poses


def _straight(n: int, step_m: float) -> np.ndarray:
    """(n, 4, 4) poses driving `step_m` per frame along z."""
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = step_m * np.arange(n)
    return poses


def _scaled(poses: np.ndarray, scale: float) -> np.ndarray:
    scaled = poses.copy()
    scaled[:, :3, 3] *= scale
    return scaled


def test_the_default_segment_lengths_are_the_devkits(curved_gt):
    pred = curved_gt.copy()
    pred[:, 0, 3] += 0.02 * np.arange(len(pred))
    default = kitti_errors(curved_gt, pred).to_dict()
    assert default == kitti_errors(curved_gt, pred, segment_lengths_m=SEGMENT_LENGTHS_M).to_dict()
    assert sorted(default["per_length"]) == ["100", "200", "300"]  # a 399 m path


def test_short_segments_measure_a_path_shorter_than_100_m():
    gt = _straight(40, 1.0)
    pred = _scaled(gt, 1.1)
    assert kitti_errors(gt, pred).t_err_percent is None
    errors = kitti_errors(gt, pred, segment_lengths_m=[0.5, 1.0, 10.0])
    # starts 0, 10, 20, 30; a segment ends at the first frame strictly beyond its length, so
    # 0.5 m and 1 m segments span 1 m and 2 m, 10 m ones 11 m (three starts reach that far)
    assert {k: v.segments for k, v in errors.per_length.items()} == {0.5: 4, 1.0: 4, 10.0: 3}
    per_length = {k: v.t_err_percent for k, v in errors.per_length.items()}
    assert per_length == pytest.approx({0.5: 20.0, 1.0: 20.0, 10.0: 11.0})
    assert errors.segments == 11
    assert errors.t_err_percent == pytest.approx((4 * 20.0 + 4 * 20.0 + 3 * 11.0) / 11)
    assert errors.r_err_deg_per_100m == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="positive"):
        kitti_errors(gt, pred, segment_lengths_m=[0.0, 10.0])


def test_relative_step_errors_are_the_translation_error_per_step_length():
    gt = _straight(6, 0.5)
    pred = _scaled(gt, 1.2)
    assert relative_step_errors_percent(gt, pred) == pytest.approx(np.full(5, 20.0))


def test_scene_errors_measure_the_used_frames_a_run_wrote(tmp_path):
    gt_all = _straight(60, 0.5)
    gt_all[:, 0, 3] = 100.0  # the ground truth is not at the origin
    used = np.arange(4, 60, 2)
    pred = _scaled(np.linalg.inv(gt_all[used[0]]) @ gt_all[used], 0.9)
    (tmp_path / "trajectory.txt").write_text(format_kitti_poses(pred))
    (tmp_path / "frame_indices.txt").write_text("".join(f"{i}\n" for i in used))
    run_metrics = {"ate_m": 1.5, "frames_used": len(used), "seconds_per_frame": 0.25}
    (tmp_path / "metrics.json").write_text(json.dumps(run_metrics))
    scene = SimpleNamespace(ground_truth_T_world_cam=gt_all, times_s=0.1 * np.arange(60))
    measured = scene_errors(tmp_path, scene, [5.0])
    # used frames 1 m apart: starts at 0, 10 and 20 m, each 5 m segment spans 6 m
    assert measured["segments"] == 3 and measured["t_err_percent"] == pytest.approx(12.0)
    assert measured["path_length_m"] == pytest.approx(27.0)
    assert measured["ate_m"] == 1.5 and measured["seconds_per_frame"] == 0.25
    no_gt = scene_errors(tmp_path, SimpleNamespace(), [5.0])
    assert no_gt["t_err_percent"] is None and no_gt["path_length_m"] is None
