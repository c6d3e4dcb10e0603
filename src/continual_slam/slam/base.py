"""SlamBackend: turns per-frame odometry into a trajectory (and, with loops, a pose graph)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from continual_slam.data.types import Frame


@dataclass
class SceneGroundTruth:
    """What is known of a scene's true geometry, for scoring a backend's outputs.

    T_world_cam: (N, 4, 4) camera-to-world ground-truth poses indexed by the scene's frame index
    (any world frame: a backend relates them to its first used frame), or None.
    depth_m: the ground-truth z-depth (1, H, W) in metres of a scene frame index, at the size of
    the frames' images (inf: sky, NaN: no measurement), None for a frame without it; or None
    when the scene has no ground-truth depth. A callable, so frames are read only when needed.
    """

    T_world_cam: np.ndarray | None = None
    depth_m: Callable[[int], Tensor | None] | None = None


class SlamBackend(ABC):
    """Receives every used frame with its odometry step and keeps the trajectory.

    The caller's order, per scene:

    1. ``reset()`` at scene start, then, every scene, ``set_networks(depth_net, pose_net)`` with
       the odometry learner's networks (reset may forget them; backends that need none ignore
       the call);
    2. ``add_frame(frame, T_prev_cur)`` per used frame;
    3. ``trajectory()`` (optimised) and ``odometry_trajectory()`` (chained odometry) at any time,
       ``latest_pose()`` and ``loops_accepted()`` after every frame;
    4. at scene end ``summary()`` (counts for metrics.json) and ``write_outputs(folder,
       ground_truth)`` (backend-specific files in the scene's output folder, returns metrics
       for metrics.json).

    An in-scene checkpoint takes ``state_dict()`` between two frames; resuming runs ``reset()``,
    ``set_networks(...)``, ``load_state_dict(state)`` and goes on with the next frame, and then
    ends (on CPU) bit-identical to a run without the interruption.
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

    def latest_pose(self) -> np.ndarray | None:
        """(4, 4) T_world_cam of the last used frame as estimated now, None before the first;
        what a live caller asks after every frame (backends override it to stay O(1))."""
        _, T_world_cam = self.trajectory()
        return T_world_cam[-1] if len(T_world_cam) else None

    def loops_accepted(self) -> int:
        """Loop closures accepted so far in the scene (none for a backend without them)."""
        return 0

    @abstractmethod
    def state_dict(self) -> dict:
        """Everything add_frame() and the outputs depend on, as plain Python values and torch
        tensors (no numpy arrays), so ``torch.load(..., weights_only=True)`` reads it back. The
        networks are not part of it: they belong to the learner."""

    @abstractmethod
    def load_state_dict(self, state: dict) -> None:
        """Continue the scene a state_dict() was taken of; called after reset() and
        set_networks(). Raises ValueError when the state is of another backend, lacks keys or
        was saved with other settings (afterwards the backend needs a reset())."""

    def summary(self) -> dict:
        return {}

    def write_outputs(
        self, folder: Path, ground_truth: SceneGroundTruth | None = None, figures: bool = True
    ) -> dict:
        """Write backend-specific files of the finished scene into ``folder`` (which exists);
        returns metrics for metrics.json. ``ground_truth``, where the scene has any, lets a
        backend score what it built (e.g. its map) against the world; None skips the scoring.
        Without ``figures`` (outputs.figures=false) a backend draws no PNG."""
        return {}


def check_state(state: object, kind: str, keys: Iterable[str]) -> None:
    """Raise ValueError unless ``state`` is a dict whose ``type`` is ``kind`` and whose other
    keys are exactly ``keys``."""
    if not isinstance(state, dict):
        raise ValueError(f"a {kind} state must be a dict, got {type(state).__name__}")
    if state.get("type") != kind:
        raise ValueError(f"the state is of {state.get('type')!r}, not of {kind!r}")
    expected = {"type", *keys}
    missing, unexpected = sorted(expected - set(state)), sorted(set(state) - expected)
    if missing or unexpected:
        raise ValueError(f"{kind} state: missing keys {missing}, unexpected keys {unexpected}")


def check_settings(kind: str, saved: dict, current: dict) -> None:
    """Raise ValueError naming the settings in which a saved state's part differs from this one
    (replaying a scene under other settings would not reproduce it)."""
    if not isinstance(saved, dict):
        raise ValueError(f"{kind} state: settings must be a dict, got {type(saved).__name__}")
    names = sorted(set(saved) | set(current))
    differing = [
        f"{n} {saved.get(n)!r} != {current.get(n)!r}"
        for n in names
        if saved.get(n) != current.get(n)
    ]
    if differing:
        raise ValueError(f"{kind} state was saved with other settings: {', '.join(differing)}")


def poses_state(poses: np.ndarray) -> torch.Tensor:
    """(N, 4, 4) float64 poses as a tensor for a state_dict."""
    return torch.from_numpy(np.array(poses, np.float64))


def poses_from_state(poses: torch.Tensor) -> list[np.ndarray]:
    """The inverse of poses_state: a list of N separate (4, 4) float64 arrays, laid out as the
    products of the live run are (C-contiguous, each its own buffer)."""
    array = np.asarray(poses, np.float64)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"poses in a state must be (N, 4, 4), got {array.shape}")
    return [np.array(pose) for pose in array]
