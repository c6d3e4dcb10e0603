"""How well a scene's loop closures match its ground truth's revisits.

A loop pair (earlier, later) is true when the ground truth puts the two cameras within
`true_distance_m` and `true_angle_deg` of each other. A revisit frame is a used frame with a
true partner more than `exclude_recent` used frames before it (where the detector searches);
consecutive revisit frames form one revisit (one pass through a place seen before).

- precision: true accepted loops / accepted loops (candidate_precision: of the proposed ones);
- recall: revisit frames that are the later frame of a true accepted loop / revisit frames; a
  detector with a cooldown after each accepted loop cannot reach 1, so revisit_recall counts the
  revisits (runs of revisit frames) with at least one true accepted loop.

`loop_pair_errors` measures what a loop did to the path: how far the estimate places a loop's
two cameras from where the ground truth has them, relative to each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def pose_distance(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Distance (m) and rotation angle (deg) between two (4, 4) camera poses."""
    cosine = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    angle = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), angle


def loop_pair_errors(
    pairs: Sequence[tuple[int, int]], T_world_cam: np.ndarray, T_world_cam_true: np.ndarray
) -> list[float]:
    """Per loop pair (earlier, later), as positions among the used frames: the translation (m)
    of the estimate's relative pose of the pair against the ground truth's,
    ``|t(inv(T_true_rel) @ T_rel)|`` with ``T_rel = inv(T_world_cam[earlier]) @
    T_world_cam[later]``. T_world_cam, T_world_cam_true: (N, 4, 4)."""
    errors = []
    for earlier, later in pairs:
        estimate = np.linalg.inv(T_world_cam[earlier]) @ T_world_cam[later]
        truth = np.linalg.inv(T_world_cam_true[earlier]) @ T_world_cam_true[later]
        errors.append(float(np.linalg.norm((np.linalg.inv(truth) @ estimate)[:3, 3])))
    return errors


def loop_detection_quality(
    pairs: Sequence[tuple[int, int, bool]],
    T_world_cam: np.ndarray,
    exclude_recent: int,
    true_distance_m: float = 2.0,
    true_angle_deg: float = 15.0,
) -> dict:
    """pairs: (earlier, later, accepted) per proposed loop, as positions among the used frames;
    T_world_cam: (N, 4, 4) ground truth of the used frames. Returns loops_true_accepted,
    loops_false_accepted, loop_precision, loop_candidate_precision (None without loops),
    revisit_frames, revisits, loop_recall and revisit_recall (None without revisits)."""
    T = np.asarray(T_world_cam, np.float64)
    positions = T[:, :3, 3]

    def is_true(earlier: int, later: int) -> bool:
        distance, angle = pose_distance(T[earlier], T[later])
        return distance <= true_distance_m and angle <= true_angle_deg

    revisit = np.zeros(len(T), bool)
    for later in range(exclude_recent + 1, len(T)):  # the detector's search range
        near = np.linalg.norm(positions[: later - exclude_recent] - positions[later], axis=1)
        revisit[later] = any(
            is_true(int(e), later) for e in np.flatnonzero(near <= true_distance_m)
        )
    truth = [(e, l, accepted, is_true(e, l)) for e, l, accepted in pairs]
    accepted_true = [l for _, l, accepted, true in truth if accepted and true]
    accepted = sum(accepted for _, _, accepted, _ in truth)
    runs = _runs(revisit)
    recalled = set(accepted_true)
    return {
        "loops_true_accepted": len(accepted_true),
        "loops_false_accepted": accepted - len(accepted_true),
        "loop_precision": len(accepted_true) / accepted if accepted else None,
        "loop_candidate_precision": (
            sum(true for *_, true in truth) / len(truth) if truth else None
        ),
        "revisit_frames": int(revisit.sum()),
        "revisits": len(runs),
        "loop_recall": len(recalled & set(np.flatnonzero(revisit).tolist())) / revisit.sum()
        if revisit.any()
        else None,
        "revisit_recall": (
            sum(any(first <= l <= last for l in recalled) for first, last in runs) / len(runs)
            if runs
            else None
        ),
    }


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) of each run of True."""
    runs, start = [], None
    for i, flag in enumerate(flags):
        if flag and start is None:
            start = i
        if not flag and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(flags) - 1))
    return runs
