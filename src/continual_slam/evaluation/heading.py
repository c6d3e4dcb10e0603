"""How much a trajectory turns: the heading (yaw about the camera's vertical axis) over a scene.

Camera frames follow KITTI: x right, y down, z forward, so the heading of a pose is the angle of
its forward axis (the rotation's third column) in the x-z plane of the world.
"""

from __future__ import annotations

import numpy as np


def headings_rad(T_world_cam: np.ndarray) -> np.ndarray:
    """(N,) unwrapped heading in rad of each (N, 4, 4) camera-to-world pose, atan2(f_x, f_z) of
    the forward axis f; unwrapped so a 270-degree turn reads 270, not -90."""
    poses = np.asarray(T_world_cam, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    forward = poses[:, :3, 2]
    return np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))


def heading_change_deg(T_world_cam: np.ndarray) -> float:
    """The range of headings a trajectory covers, in degrees: max - min of the unwrapped heading.

    A straight drive gives about 0, one right-angle turn 90 (also when it later turns back), a
    lap round a block 360. 0 for fewer than two poses.

    Turning right in two steps of 45 degrees (rotations about the camera's y axis):

        >>> angles = np.radians([0.0, 45.0, 90.0])
        >>> poses = np.tile(np.eye(4), (3, 1, 1))
        >>> poses[:, 0, 0] = poses[:, 2, 2] = np.cos(angles)
        >>> poses[:, 0, 2], poses[:, 2, 0] = np.sin(angles), -np.sin(angles)
        >>> round(heading_change_deg(poses), 6)
        90.0
    """
    if len(T_world_cam) < 2:
        return 0.0
    heading = headings_rad(T_world_cam)
    return float(np.degrees(heading.max() - heading.min()))
