"""Keyframes of a whole scene: the frames the online loop's min-distance skip would use."""

from __future__ import annotations

import numpy as np


def keyframe_indices(
    times_s: np.ndarray, speeds_mps: np.ndarray, min_distance_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the used frames and the distance driven into each, from (N,) times and speeds.

    The same rule as `continual_slam.adaptation.frame_gate.MinDistanceGate`: the first frame is used
    (distance 0); a later frame once the distance driven since the last used one (mean absolute
    speed times elapsed time per interval, summed over skipped frames) reaches min_distance_m.
    Returns (indices (M,) int64, distances_m (M,) float64).
    """
    if min_distance_m < 0:
        raise ValueError(f"min_distance_m must be non-negative, got {min_distance_m}")
    times_s = np.asarray(times_s, np.float64)
    speeds_mps = np.abs(np.asarray(speeds_mps, np.float64))
    if times_s.shape != speeds_mps.shape or times_s.ndim != 1:
        raise ValueError(
            f"times_s {times_s.shape} and speeds_mps {speeds_mps.shape} must be equal-length 1-D"
        )
    if len(times_s) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    interval_m = 0.5 * (speeds_mps[1:] + speeds_mps[:-1]) * np.abs(np.diff(times_s))
    indices, distances = [0], [0.0]
    accumulated_m = 0.0
    for index, step_m in enumerate(interval_m, start=1):
        accumulated_m += float(step_m)
        if accumulated_m >= min_distance_m:
            indices.append(index)
            distances.append(accumulated_m)
            accumulated_m = 0.0
    return np.asarray(indices, np.int64), np.asarray(distances)
