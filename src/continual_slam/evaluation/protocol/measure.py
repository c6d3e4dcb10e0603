"""The errors of one deployed scene, measured again from the run's files.

A run's metrics.json holds t_err / r_err over the devkit's 100..800 m segments, which a short
synthetic scene does not reach; the protocol measures with its own segment lengths instead, from
the scene's trajectory.txt and frame_indices.txt and the scene's ground truth.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from continual_slam.evaluation.kitti_metric import kitti_errors, path_distances_m
from continual_slam.evaluation.trajectory_io import read_kitti_poses


@dataclass
class SceneTrajectories:
    """Used frames of one deployed scene: indices (N,), estimate and ground truth (N, 4, 4)
    T_world_cam, both starting at the identity, and their timestamps (N,) in s (or None)."""

    frame_indices: np.ndarray
    pred_T_world_cam: np.ndarray
    gt_T_world_cam: np.ndarray | None
    times_s: np.ndarray | None


def load_scene_trajectories(scene_dir: Path, scene) -> SceneTrajectories:
    """The estimate a run wrote into `scene_dir` and the matching ground truth of `scene`."""
    pred = read_kitti_poses(scene_dir / "trajectory.txt")
    indices = np.loadtxt(scene_dir / "frame_indices.txt", dtype=int, ndmin=1)
    if len(indices) != len(pred):
        raise ValueError(
            f"{scene_dir}: {len(indices)} frame indices but {len(pred)} poses in trajectory.txt"
        )
    gt_all = getattr(scene, "ground_truth_T_world_cam", None)
    gt = None
    if gt_all is not None:
        gt = np.asarray(gt_all)[indices]
        gt = np.linalg.inv(gt[0]) @ gt
    times = getattr(scene, "times_s", None)
    times = None if times is None else np.asarray(times)[indices]
    return SceneTrajectories(indices, pred, gt, times)


def scene_errors(scene_dir: Path, scene, segment_lengths_m: Sequence[float]) -> dict:
    """t_err (%), r_err (deg/100 m) over `segment_lengths_m` (None without a long enough path or
    without ground truth), plus the run's own ATE, path length and timing from metrics.json."""
    trajectories = load_scene_trajectories(scene_dir, scene)
    run_metrics = json.loads((scene_dir / "metrics.json").read_text())
    errors = {"t_err_percent": None, "r_err_deg_per_100m": None, "segments": 0}
    path_length_m = None
    if trajectories.gt_T_world_cam is not None and len(trajectories.frame_indices) >= 2:
        kitti = kitti_errors(
            trajectories.gt_T_world_cam,
            trajectories.pred_T_world_cam,
            trajectories.times_s,
            segment_lengths_m=segment_lengths_m,
        )
        errors = {
            "t_err_percent": kitti.t_err_percent,
            "r_err_deg_per_100m": kitti.r_err_deg_per_100m,
            "segments": kitti.segments,
        }
        path_length_m = float(path_distances_m(trajectories.gt_T_world_cam)[-1])
    return {
        **errors,
        "path_length_m": path_length_m,
        "ate_m": run_metrics.get("ate_m"),
        "frames_used": run_metrics["frames_used"],
        "seconds_per_frame": run_metrics["seconds_per_frame"],
        "update_steps_mean": run_metrics.get("update_steps_mean"),
        "scene_dir": str(scene_dir),
    }


def relative_step_errors_percent(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray
) -> np.ndarray:
    """(N - 1,) translation error of each frame-to-frame motion over its true length, in %.

    error = inv(pred_delta) * gt_delta with delta = inv(T_{i-1}) * T_i; both inputs (N, 4, 4).
    """
    inv = np.linalg.inv
    gt_delta = inv(gt_T_world_cam[:-1]) @ gt_T_world_cam[1:]
    pred_delta = inv(pred_T_world_cam[:-1]) @ pred_T_world_cam[1:]
    error = inv(pred_delta) @ gt_delta
    step_m = np.linalg.norm(gt_delta[:, :3, 3], axis=1)
    return 100.0 * np.linalg.norm(error[:, :3, 3], axis=1) / np.maximum(step_m, 1e-9)
