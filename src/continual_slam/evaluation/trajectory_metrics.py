"""ATE and RPE through evo, and the per-scene metrics of a run (no alignment: the method is metric).

evo's trajectory classes are built from copies and its in-place alignment is never used: the
prediction is aligned beforehand by evaluation.alignment, so no caller's array is mutated.
"""

from __future__ import annotations

import numpy as np
from evo.core import filters, metrics
from evo.core.trajectory import PosePath3D

from continual_slam.evaluation.alignment import align_trajectory
from continual_slam.evaluation.heading import heading_change_deg
from continual_slam.evaluation.kitti_metric import kitti_errors, path_distances_m

STATISTICS = ("rmse", "mean", "median", "std", "min", "max")
DELTA_UNITS = ("frames", "meters")
RPE_RELATIONS = {
    "translation": metrics.PoseRelation.translation_part,
    "rotation": metrics.PoseRelation.rotation_angle_deg,
}


def _paths(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, align: str
) -> tuple[PosePath3D, PosePath3D]:
    pred = align_trajectory(gt_T_world_cam, pred_T_world_cam, align)
    gt = np.array(gt_T_world_cam, np.float64, copy=True)
    return PosePath3D(poses_se3=list(gt)), PosePath3D(poses_se3=list(pred))


def _statistics(metric: metrics.PE) -> dict:
    values = metric.get_all_statistics()
    return {**{name: float(values[name]) for name in STATISTICS}, "count": len(metric.error)}


def _ape(gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, align: str) -> metrics.APE:
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data(_paths(gt_T_world_cam, pred_T_world_cam, align))
    return ape


def ape_errors(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, align: str = "none"
) -> np.ndarray:
    """(N,) position error (m) of each aligned predicted pose, both (N, 4, 4): evo's APE."""
    return _ape(gt_T_world_cam, pred_T_world_cam, align).error


def ape_statistics(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, align: str = "none"
) -> dict:
    """evo's APE (translation part, m): rmse, mean, median, std, min, max and count (N)."""
    return _statistics(_ape(gt_T_world_cam, pred_T_world_cam, align))


def _rpe(
    gt_T_world_cam: np.ndarray,
    pred_T_world_cam: np.ndarray,
    delta: float,
    delta_unit: str,
    relation: str,
    align: str,
) -> metrics.RPE:
    if delta_unit not in DELTA_UNITS:
        raise ValueError(f"unknown delta unit {delta_unit!r}; choose frames or meters")
    if relation not in RPE_RELATIONS:
        raise ValueError(f"unknown relation {relation!r}; choose {' or '.join(RPE_RELATIONS)}")
    if not delta > 0 or (delta_unit == "frames" and float(delta) != int(delta)):
        raise ValueError(f"delta must be positive (a whole number of frames), got {delta}")
    rpe = metrics.RPE(
        RPE_RELATIONS[relation],
        delta=float(delta),
        delta_unit=metrics.Unit[delta_unit],
        all_pairs=False,
    )
    try:
        rpe.process_data(_paths(gt_T_world_cam, pred_T_world_cam, align))
    except filters.FilterException as error:
        raise ValueError(str(error)) from None
    return rpe


def rpe_errors(
    gt_T_world_cam: np.ndarray,
    pred_T_world_cam: np.ndarray,
    delta: float = 1,
    delta_unit: str = "frames",
    relation: str = "translation",
    align: str = "none",
) -> np.ndarray:
    """(M,) evo's RPE of consecutive pose pairs delta frames or metres apart, both (N, 4, 4).

    relation "translation" gives metres, "rotation" degrees. As in evo, pairs are picked along
    the prediction (the KITTI devkit picks segments along the ground truth) and start at pose 0.
    """
    return _rpe(gt_T_world_cam, pred_T_world_cam, delta, delta_unit, relation, align).error


def rpe_statistics(
    gt_T_world_cam: np.ndarray,
    pred_T_world_cam: np.ndarray,
    delta: float = 1,
    delta_unit: str = "frames",
    relation: str = "translation",
    align: str = "none",
) -> dict:
    """Statistics of rpe_errors: rmse, mean, median, std, min, max and count (pairs)."""
    return _statistics(_rpe(gt_T_world_cam, pred_T_world_cam, delta, delta_unit, relation, align))


def scene_trajectory_metrics(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, times_s: np.ndarray | None = None
) -> dict:
    """t_err / r_err (None when the scene is shorter than 100 m), ATE and RPE of one scene, the
    path lengths and how much the ground truth turns.

    Both trajectories hold the used frames only; the ground truth is re-expressed in the frame of
    its first pose, as the prediction starts at the identity. ate_m is the unaligned APE RMSE,
    ate_percent_of_path it as a percentage of the ground truth's path length, rpe_trans_m the
    RMSE of the frame-to-frame RPE (NaN for a single frame), path_length_ratio the estimate's
    path length over the ground truth's (1 for the right metric scale; None for a path of 0 m),
    heading_change_deg the range of the ground truth's heading (evaluation.heading).
    """
    gt = np.linalg.inv(gt_T_world_cam[0]) @ gt_T_world_cam
    kitti = kitti_errors(gt, pred_T_world_cam, times_s)
    rpe = rpe_statistics(gt, pred_T_world_cam)["rmse"] if len(gt) > 1 else float("nan")
    ate_m = ape_statistics(gt, pred_T_world_cam)["rmse"]
    gt_length_m = float(path_distances_m(gt)[-1])
    estimate_length_m = float(path_distances_m(np.asarray(pred_T_world_cam))[-1])
    moved = gt_length_m > 0.0
    return {
        "t_err_percent": kitti.t_err_percent,
        "r_err_deg_per_100m": kitti.r_err_deg_per_100m,
        "kitti_segments": kitti.segments,
        "ate_m": ate_m,
        "ate_percent_of_path": 100.0 * ate_m / gt_length_m if moved else None,
        "rpe_trans_m": rpe,
        "path_length_m": gt_length_m,
        "estimate_path_length_m": estimate_length_m,
        "path_length_ratio": estimate_length_m / gt_length_m if moved else None,
        "heading_change_deg": heading_change_deg(gt),
    }
