"""Aligning a predicted trajectory to the ground truth before measuring it.

The method predicts metric poses, so the default is no alignment. The other modes exist to compare
with methods that are not metric (monocular VO), with the semantics of kitti-odom-eval's `--align`:

- "scale": the least-squares scale s = sum(p_gt . p_pred) / sum(p_pred . p_pred) of the positions
  about the world origin (both trajectories start there), no rotation or translation.
- "se3": the rigid motion (6-DoF) of Umeyama's method on the positions.
- "sim3": the similarity (7-DoF) of Umeyama's method on the positions.

evo's `--correct_scale` alone is different from "scale": it applies only the scale of the 7-DoF
Umeyama fit. A left-multiplied rigid motion cancels in relative poses, so "se3" leaves the KITTI
segment errors and the RPE unchanged; it matters for the ATE.
"""

from __future__ import annotations

import numpy as np

ALIGNMENTS = ("none", "scale", "se3", "sim3")


def umeyama(
    src_xyz: np.ndarray, dst_xyz: np.ndarray, with_scale: bool
) -> tuple[np.ndarray, np.ndarray, float]:
    """R (3, 3), t (3,), s minimising sum ||dst - (s R src + t)||^2 over (N, 3) point pairs.

    Umeyama, "Least-squares estimation of transformation parameters between two point
    patterns", PAMI 1991; R is a proper rotation (det +1) even where a reflection fits better.
    s is 1.0 without scale. Points spanning less than a plane leave R undetermined: ValueError.
    """
    src_xyz, dst_xyz = np.asarray(src_xyz, np.float64), np.asarray(dst_xyz, np.float64)
    if src_xyz.shape != dst_xyz.shape or src_xyz.ndim != 2 or src_xyz.shape[1] != 3:
        raise ValueError(f"point sets {src_xyz.shape} and {dst_xyz.shape} must both be (N, 3)")
    src_mean, dst_mean = src_xyz.mean(axis=0), dst_xyz.mean(axis=0)
    src_centred, dst_centred = src_xyz - src_mean, dst_xyz - dst_mean
    covariance = dst_centred.T @ src_centred / len(src_xyz)
    U, singular, Vt = np.linalg.svd(covariance)
    if singular[1] <= 1e-12 * max(singular[0], 1e-300):
        raise ValueError(
            "the positions are (nearly) collinear: a rotation cannot be estimated from them"
        )
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = float(np.trace(np.diag(singular) @ S) / (src_centred**2).sum(axis=1).mean())
    if not with_scale:
        s = 1.0
    t = dst_mean - s * R @ src_mean
    return R, t, s


def least_squares_scale(gt_xyz: np.ndarray, pred_xyz: np.ndarray) -> float:
    """s minimising sum ||gt - s pred||^2 over (N, 3) positions."""
    denominator = float((pred_xyz**2).sum())
    if denominator == 0.0:
        raise ValueError("every predicted position is the origin: no scale can be estimated")
    return float((gt_xyz * pred_xyz).sum() / denominator)


def align_trajectory(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, align: str = "none"
) -> np.ndarray:
    """A new (N, 4, 4) prediction aligned to the (N, 4, 4) ground truth; inputs are not touched.

    A similarity (s, R, t) maps each predicted pose to [R R_i | s R t_i + t].

    A prediction at half the true scale, aligned by its least-squares scale:

        >>> gt = np.tile(np.eye(4), (3, 1, 1))
        >>> gt[:, 0, 3] = [0.0, 1.0, 2.0]
        >>> half = gt.copy()
        >>> half[:, 0, 3] *= 0.5
        >>> align_trajectory(gt, half, "scale")[:, 0, 3].tolist()
        [0.0, 1.0, 2.0]
    """
    if align not in ALIGNMENTS:
        raise ValueError(f"unknown alignment {align!r}; choose one of {', '.join(ALIGNMENTS)}")
    if np.shape(gt_T_world_cam) != np.shape(pred_T_world_cam) or np.ndim(gt_T_world_cam) != 3:
        raise ValueError(
            f"ground truth {np.shape(gt_T_world_cam)} and prediction "
            f"{np.shape(pred_T_world_cam)} must both be (N, 4, 4) with the same N"
        )
    aligned = np.array(pred_T_world_cam, np.float64, copy=True)
    if align == "none":
        return aligned
    gt_xyz, pred_xyz = gt_T_world_cam[:, :3, 3], aligned[:, :3, 3]
    if align == "scale":
        R, t, s = np.eye(3), np.zeros(3), least_squares_scale(gt_xyz, pred_xyz)
    else:
        R, t, s = umeyama(pred_xyz, gt_xyz, with_scale=align == "sim3")
    aligned[:, :3, :3] = R @ aligned[:, :3, :3]
    aligned[:, :3, 3] = s * pred_xyz @ R.T + t
    return aligned
