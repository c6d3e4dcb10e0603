"""SlamBackend: turns per-frame odometry into a trajectory (and, with loops, a pose graph)."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from continual_slam.data.types import Frame


class SlamBackend(ABC):
    """Receives every used frame with its odometry step and keeps the trajectory.

    Order: reset() at scene start, add_frame() per used frame, trajectory() at any time,
    summary() at scene end (backend-specific counts for metrics.json).
    """

    @abstractmethod
    def reset(self) -> None:
        """Forget the previous scene."""

    @abstractmethod
    def add_frame(self, frame: Frame, T_prev_cur: np.ndarray | None) -> None:
        """Add a used frame. T_prev_cur: (4, 4) pose of this camera in the previous used frame's
        camera (None for the first frame of a scene, which defines the world frame)."""

    @abstractmethod
    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(frame_indices (N,), T_world_cam (N, 4, 4)) of the used frames so far."""

    def summary(self) -> dict:
        return {}
