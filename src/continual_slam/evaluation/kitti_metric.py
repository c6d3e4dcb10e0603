"""The KITTI odometry error (t_err, r_err) exactly as the official devkit computes it.

Start frames every 10 frames; segment lengths 100, 200, ..., 800 m measured along the
ground-truth path; a segment exists only where the path beyond its start is longer than its
length (its last frame is the first one strictly beyond); error = inv(pred_delta) * gt_delta with
delta = inv(T_first) * T_last; t_err = translation norm / length, r_err = rotation angle / length;
both averaged over all segments and reported in % and deg/100 m.

Breakdowns as the devkit plots them (`saveErrorPlots`): per segment length; per speed in bins
centred on 2, 4, ..., 24 m/s holding the segments within 2 m/s of the centre (so neighbouring
bins overlap and a segment counts in up to two); a bin only where it holds at least 3 segments.
A segment's speed is its length over its duration (the devkit assumes 10 Hz: 0.1 s per frame of
the segment, both ends counted).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from continual_slam.evaluation.alignment import align_trajectory

SEGMENT_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
STEP_FRAMES = 10
SPEED_BIN_CENTRES_MPS = tuple(float(v) for v in range(2, 25, 2))
SPEED_BIN_HALF_WIDTH_MPS = 2.0
MIN_SEGMENTS_PER_BIN = 3


@dataclass
class SegmentErrors:
    """Per-segment errors: first frame, length (m), t_err (1/1), r_err (rad/m), speed (m/s)."""

    first_frame: np.ndarray
    length_m: np.ndarray
    t_err: np.ndarray
    r_err_rad_per_m: np.ndarray
    speed_mps: np.ndarray


@dataclass
class BinErrors:
    """Averages over the segments of one length or speed bin (%, deg/100 m, count)."""

    t_err_percent: float
    r_err_deg_per_100m: float
    segments: int

    def to_dict(self) -> dict:
        return {
            "t_err_percent": self.t_err_percent,
            "r_err_deg_per_100m": self.r_err_deg_per_100m,
            "segments": self.segments,
        }


@dataclass
class KittiErrors:
    """Averages over all segments, None when the path is shorter than the shortest segment.

    per_length: segment length (m) -> its bin; per_speed: bin centre (m/s) -> its bin.
    """

    t_err_percent: float | None
    r_err_deg_per_100m: float | None
    segments: int
    per_length: dict[float, BinErrors] = field(default_factory=dict)
    per_speed: dict[float, BinErrors] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "t_err_percent": self.t_err_percent,
            "r_err_deg_per_100m": self.r_err_deg_per_100m,
            "segments": self.segments,
            "per_length": {f"{k:g}": v.to_dict() for k, v in self.per_length.items()},
            "per_speed": {f"{k:g}": v.to_dict() for k, v in self.per_speed.items()},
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


def _bin(segments: SegmentErrors, members: np.ndarray) -> BinErrors:
    return BinErrors(
        t_err_percent=float(segments.t_err[members].mean() * 100.0),
        r_err_deg_per_100m=float(np.degrees(segments.r_err_rad_per_m[members].mean()) * 100.0),
        segments=int(members.sum()),
    )


def kitti_errors(
    gt_T_world_cam: np.ndarray,
    pred_T_world_cam: np.ndarray,
    times_s: np.ndarray | None = None,
    align: str = "none",
    segment_lengths_m: Sequence[float] = SEGMENT_LENGTHS_M,
) -> KittiErrors:
    """t_err (%) and r_err (deg/100 m) averaged over all segments, with the devkit breakdowns.

    Both trajectories (N, 4, 4); align: none, scale, se3 or sim3 (see evaluation.alignment),
    applied to the prediction before the segments are measured. segment_lengths_m: the devkit's
    100..800 m unless given (shorter ones for scenes shorter than 100 m; no longer devkit-exact).

    A 150 m straight drive estimated 10 % too short. Each 100 m segment ends at the first frame
    strictly beyond 100 m, here 101 m on, so the error is 10.1 m per 100 m; aligning the scale
    removes it:

        >>> gt = np.tile(np.eye(4), (151, 1, 1))
        >>> gt[:, 2, 3] = np.arange(151.0)
        >>> short = gt.copy()
        >>> short[:, 2, 3] *= 0.9
        >>> errors = kitti_errors(gt, short)
        >>> round(errors.t_err_percent, 6), round(errors.r_err_deg_per_100m, 6), errors.segments
        (10.1, 0.0, 5)
        >>> round(kitti_errors(gt, short, align="scale").t_err_percent, 6)
        0.0
    """
    lengths_m = tuple(float(length) for length in segment_lengths_m)
    if not lengths_m or min(lengths_m) <= 0.0:
        raise ValueError(f"segment lengths must be positive and at least one, got {lengths_m}")
    pred_T_world_cam = align_trajectory(gt_T_world_cam, pred_T_world_cam, align)
    segments = segment_errors(gt_T_world_cam, pred_T_world_cam, lengths_m, times_s=times_s)
    if not len(segments.t_err):
        return KittiErrors(None, None, 0)
    overall = _bin(segments, np.ones(len(segments.t_err), bool))
    per_length = {}
    for length in lengths_m:
        members = segments.length_m == length
        if members.sum() >= MIN_SEGMENTS_PER_BIN:
            per_length[length] = _bin(segments, members)
    per_speed = {}
    for centre in SPEED_BIN_CENTRES_MPS:
        members = np.abs(segments.speed_mps - centre) < SPEED_BIN_HALF_WIDTH_MPS
        if members.sum() >= MIN_SEGMENTS_PER_BIN:
            per_speed[centre] = _bin(segments, members)
    return KittiErrors(
        overall.t_err_percent, overall.r_err_deg_per_100m, overall.segments, per_length, per_speed
    )
