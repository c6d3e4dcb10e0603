"""The KITTI odometry error (t_err, r_err) exactly as the official devkit computes it.

Start frames every 10 frames; segment lengths 100, 200, ..., 800 m measured along the
ground-truth path; a segment exists only where the path beyond its start is longer than its
length (its last frame is the first one strictly beyond); error = inv(pred_delta) * gt_delta with
delta = inv(T_first) * T_last; t_err = translation norm / length, r_err = rotation angle / length;
both averaged over all segments and reported in % and deg/100 m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SEGMENT_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
STEP_FRAMES = 10


@dataclass
class SegmentErrors:
    """Per-segment errors: first frame, length (m), t_err (1/1), r_err (rad/m), speed (m/s)."""

    first_frame: np.ndarray
    length_m: np.ndarray
    t_err: np.ndarray
    r_err_rad_per_m: np.ndarray
    speed_mps: np.ndarray


@dataclass
class KittiErrors:
    """Averages over all segments, None when the path is shorter than the shortest segment."""

    t_err_percent: float | None
    r_err_deg_per_100m: float | None
    segments: int
    per_length: dict[float, tuple[float, float]] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "t_err_percent": self.t_err_percent,
            "r_err_deg_per_100m": self.r_err_deg_per_100m,
            "segments": self.segments,
            "per_length": {
                f"{length:g}": {"t_err_percent": t, "r_err_deg_per_100m": r}
                for length, (t, r) in self.per_length.items()
            },
        }


def path_distances_m(T_world_cam: np.ndarray) -> np.ndarray:
    """(N,) distance along the path from the first pose, by summing position steps."""
    steps = np.linalg.norm(np.diff(T_world_cam[:, :3, 3], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _rotation_angle(R: np.ndarray) -> np.ndarray:
    cos_angle = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arccos(np.clip(cos_angle, -1.0, 1.0))


def segment_errors(
    gt_T_world_cam: np.ndarray,
    pred_T_world_cam: np.ndarray,
    lengths_m: tuple[float, ...] = SEGMENT_LENGTHS_M,
    step_frames: int = STEP_FRAMES,
    times_s: np.ndarray | None = None,
) -> SegmentErrors:
    """All segment errors of a prediction against ground truth, both (N, 4, 4).

    times_s: (N,) timestamps for the segment speeds; the devkit assumes 10 Hz when absent.
    """
    if gt_T_world_cam.shape != pred_T_world_cam.shape or gt_T_world_cam.ndim != 3:
        raise ValueError(
            f"ground truth {gt_T_world_cam.shape} and prediction {pred_T_world_cam.shape} "
            "must both be (N, 4, 4) with the same N"
        )
    distances = path_distances_m(gt_T_world_cam)
    n = len(distances)
    firsts, lasts, lengths = [], [], []
    for first in range(0, n, step_frames):
        for length in lengths_m:
            beyond = np.nonzero(distances[first:] > distances[first] + length)[0]
            if len(beyond):
                firsts.append(first)
                lasts.append(first + int(beyond[0]))
                lengths.append(length)
    first_idx, last_idx = np.asarray(firsts, int), np.asarray(lasts, int)
    length_arr = np.asarray(lengths, float)
    if not len(first_idx):
        empty = np.zeros(0)
        return SegmentErrors(empty.astype(int), empty, empty, empty, empty)
    inv = np.linalg.inv
    gt_delta = inv(gt_T_world_cam[first_idx]) @ gt_T_world_cam[last_idx]
    pred_delta = inv(pred_T_world_cam[first_idx]) @ pred_T_world_cam[last_idx]
    error = inv(pred_delta) @ gt_delta
    if times_s is None:
        durations = 0.1 * (last_idx - first_idx + 1)
    else:
        durations = np.asarray(times_s)[last_idx] - np.asarray(times_s)[first_idx]
    return SegmentErrors(
        first_frame=first_idx,
        length_m=length_arr,
        t_err=np.linalg.norm(error[:, :3, 3], axis=1) / length_arr,
        r_err_rad_per_m=_rotation_angle(error[:, :3, :3]) / length_arr,
        speed_mps=length_arr / np.maximum(durations, 1e-9),
    )


def kitti_errors(
    gt_T_world_cam: np.ndarray, pred_T_world_cam: np.ndarray, times_s: np.ndarray | None = None
) -> KittiErrors:
    """t_err (%) and r_err (deg/100 m) averaged over all segments, with a per-length breakdown."""
    segments = segment_errors(gt_T_world_cam, pred_T_world_cam, times_s=times_s)
    if not len(segments.t_err):
        return KittiErrors(None, None, 0)

    def scaled(t: np.ndarray, r: np.ndarray) -> tuple[float, float]:
        return float(t.mean() * 100.0), float(np.degrees(r.mean()) * 100.0)

    per_length = {
        float(length): scaled(
            segments.t_err[segments.length_m == length],
            segments.r_err_rad_per_m[segments.length_m == length],
        )
        for length in np.unique(segments.length_m)
    }
    t_err, r_err = scaled(segments.t_err, segments.r_err_rad_per_m)
    return KittiErrors(t_err, r_err, len(segments.t_err), per_length)
