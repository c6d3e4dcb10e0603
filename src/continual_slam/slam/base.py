"""SlamBackend: turns per-frame odometry into a trajectory (and, with loops, a pose graph)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np
from torch import nn

from continual_slam.data.types import Frame


class SlamBackend(ABC):
    """Receives every used frame with its odometry step and keeps the trajectory.

    The caller's order, per scene:

    1. ``reset()`` at scene start, then, every scene, ``set_networks(depth_net, pose_net)`` with
       the odometry learner's networks (reset may forget them; backends that need none ignore
       the call);
    2. ``add_frame(frame, T_prev_cur)`` per used frame;
    3. ``trajectory()`` (optimised) and ``odometry_trajectory()`` (chained odometry) at any time;
    4. at scene end ``summary()`` (counts for metrics.json) and ``write_outputs(folder)``
       (backend-specific files in the scene's output folder, returns metrics for metrics.json).
    """

    @abstractmethod
    def reset(self) -> None:
        """Forget the previous scene."""

    def set_networks(self, depth_net: nn.Module, pose_net: nn.Module) -> None:
        """The networks of the odometry learner for this scene (DepthNet, PoseNet): a backend
        may run them (no gradients) on the frames it is given, e.g. for loop transforms and map
        depth. They keep adapting; the backend holds references, not copies."""

    @abstractmethod
    def add_frame(self, frame: Frame, T_prev_cur: np.ndarray | None) -> None:
        """Add a used frame. T_prev_cur: (4, 4) pose of this camera in the previous used frame's
        camera (None for the first frame of a scene, which defines the world frame)."""

    @abstractmethod
    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(frame_indices (N,), T_world_cam (N, 4, 4)) of the used frames so far."""

    def odometry_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """Like trajectory(), but the odometry chained without loop closure."""
        return self.trajectory()

    def summary(self) -> dict:
        return {}

    def write_outputs(self, folder: Path) -> dict:
        """Write backend-specific files of the finished scene into ``folder`` (which exists);
        returns metrics for metrics.json."""
        return {}
