"""Loop closures against the ground truth's revisits: precision and recall."""

from __future__ import annotations

import numpy as np
import pytest

from continual_slam.evaluation.loop_metrics import (
    loop_detection_quality,
    loop_pair_errors,
    pose_distance,
)


def _lap(frames_per_lap: int = 20, laps: float = 1.5, radius_m: float = 10.0) -> np.ndarray:
    """Cameras on a circle, looking along it: (N, 4, 4), the start revisited after a lap."""
    angles = np.arange(int(frames_per_lap * laps)) * 2 * np.pi / frames_per_lap
    T = np.tile(np.eye(4), (len(angles), 1, 1))
    for T_i, a in zip(T, angles, strict=True):
        T_i[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        T_i[:3, 3] = [radius_m * np.cos(a), 0.0, radius_m * np.sin(a)]
    return T


def test_pose_distance():
    T = _lap()
    distance, angle = pose_distance(T[0], T[5])  # a quarter circle
    assert distance == pytest.approx(10 * np.sqrt(2)) and angle == pytest.approx(90.0)


def test_true_and_false_loops_and_the_revisits_recalled():
    T = _lap()  # frames 20-29 revisit frames 0-9
    pairs = [(0, 20, True), (3, 23, False), (0, 25, True), (1, 21, True)]
    quality = loop_detection_quality(pairs, T, exclude_recent=10)
    assert quality["revisit_frames"] == 10 and quality["revisits"] == 1
    assert quality["loops_true_accepted"] == 2 and quality["loops_false_accepted"] == 1
    assert quality["loop_precision"] == pytest.approx(2 / 3)
    assert quality["loop_candidate_precision"] == pytest.approx(3 / 4)
    assert quality["loop_recall"] == pytest.approx(2 / 10)
    assert quality["revisit_recall"] == 1.0


def test_no_loops_and_no_revisits():
    T = _lap(laps=0.9)
    quality = loop_detection_quality([], T, exclude_recent=5)
    assert quality["revisit_frames"] == 0 and quality["loop_recall"] is None
    assert quality["loop_precision"] is None and quality["revisit_recall"] is None


def test_loop_pair_errors_are_zero_on_the_truth_and_the_offset_of_a_misplaced_camera():
    truth = np.tile(np.eye(4), (5, 1, 1))
    truth[:, 0, 3] = np.arange(5.0)  # 1 m steps along x
    assert loop_pair_errors([(0, 4), (1, 3)], truth, truth) == [0.0, 0.0]
    # a rigidly moved copy of the path keeps every relative pose
    moved = np.einsum("ij,njk->nik", _yaw(30.0, [5.0, -2.0, 1.0]), truth)
    assert np.allclose(loop_pair_errors([(0, 4)], moved, truth), [0.0])
    # the later camera placed 0.7 m from its earlier one where the truth has 3 m: 2.3 m off
    estimate = truth.copy()
    estimate[3, 0, 3] = 0.7
    assert np.allclose(loop_pair_errors([(0, 3), (0, 2)], estimate, truth), [2.3, 0.0])


def _yaw(degrees: float, translation) -> np.ndarray:
    angle = np.radians(degrees)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    T[:3, 3] = translation
    return T
