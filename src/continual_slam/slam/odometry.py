"""The odometry-only backend: chain the steps, no loop closure."""

from __future__ import annotations

import numpy as np

from continual_slam.data.types import Frame
from continual_slam.registry import SLAM_BACKENDS
from continual_slam.slam.base import SlamBackend, check_state, poses_from_state, poses_state


@SLAM_BACKENDS.register("odometry")
class OdometryBackend(SlamBackend):
    """T_world_cur = T_world_prev @ T_prev_cur, starting at the identity."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._indices: list[int] = []
        self._poses: list[np.ndarray] = []

    def add_frame(self, frame: Frame, T_prev_cur: np.ndarray | None) -> None:
        if T_prev_cur is None:
            if self._poses:
                raise ValueError("only the first frame of a scene may come without odometry")
            T_world_cam = np.eye(4)
        else:
            if not self._poses:
                raise ValueError("the first frame of a scene defines the world frame: no odometry")
            T_world_cam = self._poses[-1] @ np.asarray(T_prev_cur, np.float64)
        self._indices.append(frame.index)
        self._poses.append(T_world_cam)

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._poses:
            return np.zeros(0, np.int64), np.zeros((0, 4, 4))
        return np.asarray(self._indices, np.int64), np.stack(self._poses)

    def latest_pose(self) -> np.ndarray | None:
        return self._poses[-1] if self._poses else None

    def state_dict(self) -> dict:
        """Frame indices and the chained poses T_world_cam (N, 4, 4) float64."""
        _, poses = self.trajectory()
        return {
            "type": type(self).__name__,
            "indices": list(self._indices),
            "poses": poses_state(poses),
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, type(self).__name__, ("indices", "poses"))
        poses = poses_from_state(state["poses"])
        if len(poses) != len(state["indices"]):
            raise ValueError(f"odometry state: {len(state['indices'])} indices, {len(poses)} poses")
        self._indices = [int(index) for index in state["indices"]]
        self._poses = poses
