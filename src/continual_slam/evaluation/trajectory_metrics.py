"""Per-scene trajectory errors without alignment (the method is metric): ATE and RPE."""

from __future__ import annotations

import numpy as np

from continual_slam.evaluation.kitti_metric import kitti_errors


def absolute_trajectory_error_m(gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray) -> float:
    """RMSE of position differences, both (N, 4, 4) starting in the same world frame."""
    diff = gt_T_world_cam[:, :3, 3] - pred_T_world_cam[:, :3, 3]
    return float(np.sqrt((diff**2).sum(axis=1).mean()))


def relative_translation_error_m(gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray) -> float:
    """RMSE of the translation error of consecutive relative poses (RPE, delta = 1 frame)."""
    if len(gt_T_world_cam) < 2:
        return float("nan")
    inv = np.linalg.inv
    gt_steps = inv(gt_T_world_cam[:-1]) @ gt_T_world_cam[1:]
    pred_steps = inv(pred_T_world_cam[:-1]) @ pred_T_world_cam[1:]
    error = inv(pred_steps) @ gt_steps
    return float(np.sqrt((np.linalg.norm(error[:, :3, 3], axis=1) ** 2).mean()))


def scene_trajectory_metrics(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, times_s: np.ndarray | None = None
) -> dict:
    """t_err / r_err (None when the scene is shorter than 100 m), ATE and RPE of one scene.

    Both trajectories hold the used frames only; the ground truth is re-expressed in the frame of
    its first pose, as the prediction starts at the identity.
    """
    gt = np.linalg.inv(gt_T_world_cam[0]) @ gt_T_world_cam
    kitti = kitti_errors(gt, pred_T_world_cam, times_s)
    return {
        "t_err_percent": kitti.t_err_percent,
        "r_err_deg_per_100m": kitti.r_err_deg_per_100m,
        "kitti_segments": kitti.segments,
        "ate_m": absolute_trajectory_error_m(gt, pred_T_world_cam),
        "rpe_trans_m": relative_translation_error_m(gt, pred_T_world_cam),
        "path_length_m": float(np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1).sum()),
    }
