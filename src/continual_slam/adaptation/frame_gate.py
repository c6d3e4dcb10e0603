"""The min-distance skip: a frame is used once the robot drove far enough since the last one."""

from __future__ import annotations

from continual_slam.data.types import Frame, driven_distance_m


class MinDistanceGate:
    """Integrates speed * dt over every incoming frame and opens once min_distance_m is reached.

    The distance of skipped frames is carried over into the next used frame's interval, never
    lost: the distance returned for a used frame is everything driven since the previous used one.
    """

    def __init__(self, min_distance_m: float) -> None:
        if min_distance_m < 0:
            raise ValueError(f"min_distance_m must be non-negative, got {min_distance_m}")
        self.min_distance_m = min_distance_m
        self.reset()

    def reset(self) -> None:
        self._last_frame: Frame | None = None
        self._accumulated_m = 0.0

    def offer(self, frame: Frame) -> float | None:
        """Distance driven since the last used frame if `frame` is used, else None (skipped).

        The first frame of a scene is always used, with distance 0.
        """
        if self._last_frame is None:
            self._last_frame = frame
            return 0.0
        self._accumulated_m += driven_distance_m(self._last_frame, frame)
        self._last_frame = frame
        if self._accumulated_m < self.min_distance_m:
            return None
        distance, self._accumulated_m = self._accumulated_m, 0.0
        return distance

    def state_dict(self) -> dict:
        """The distance carried so far and the last frame offered (for in-scene checkpoints)."""
        last = self._last_frame
        return {
            "accumulated_m": self._accumulated_m,
            "last_frame": None if last is None else last.to_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self._accumulated_m = float(state["accumulated_m"])
        last = state["last_frame"]
        self._last_frame = None if last is None else Frame.from_dict(last)
