"""Trajectories with known geometry for the evaluation tests."""

from __future__ import annotations

import numpy as np
import pytest


def _rotation_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@pytest.fixture(scope="session")
def curved_gt() -> np.ndarray:
    """(400, 4, 4) T_world_cam driving 1 m per frame along a 1.5 km radius arc that climbs.

    The arc is wide enough that a segment's chord is within 0.3 % of its length.
    """
    n, radius = 400, 1500.0
    heading = np.arange(n) / radius
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i, angle in enumerate(heading):
        poses[i, :3, :3] = _rotation_y(angle)
    # KITTI camera: z forward, x right, y down; the arc turns right and the road climbs slowly.
    poses[:, 0, 3] = radius * (1.0 - np.cos(heading))
    poses[:, 2, 3] = radius * np.sin(heading)
    poses[:, 1, 3] = -0.01 * np.arange(n)
    return poses


@pytest.fixture(scope="session")
def T_known_sim3() -> tuple[np.ndarray, np.ndarray, float]:
    """A fixed similarity (R, t, s) far from the identity."""
    axis = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])
    angle = 2.1
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return R, np.array([12.0, -3.5, 40.0]), 0.37
