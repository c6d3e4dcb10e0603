"""What the online loop does with faulty input frames: a documented policy per fault.

Loaders refuse malformed files when a scene is built; this guard covers what only shows while
driving (a live stream, or files that are individually readable but wrong in sequence):

- a timestamp that is not finite or not later than the previous accepted frame's: the frame is
  skipped and counted (`frames_bad_timestamp`);
- an image of another size than the scene's first, or with non-finite pixels: the frame is
  skipped and counted (`frames_bad_image`);
- a speed reading that is not finite, negative or above `max_speed_mps`: the last valid reading
  is held instead (0 before any) and the event counted (`speed_readings_replaced`), so the
  velocity supervision never sees garbage and the frame still contributes its image.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

from continual_slam.data.types import Frame

log = logging.getLogger(__name__)


class InputGuard:
    """Checks each incoming frame; `admit(frame)` returns the frame to use, or None to skip it."""

    def __init__(self, max_speed_mps: float = 70.0) -> None:
        if not max_speed_mps > 0:
            raise ValueError(f"max_speed_mps must be positive, got {max_speed_mps}")
        self.max_speed_mps = max_speed_mps
        self.reset()

    def reset(self) -> None:
        self.last_timestamp_s: float | None = None
        self.last_valid_speed_mps: float | None = None
        self.image_shape: tuple[int, ...] | None = None
        # why the last frame admit() refused was skipped (its counter without "frames_")
        self.last_skip_reason: str | None = None
        self.counts = {
            "frames_bad_timestamp": 0,
            "frames_bad_image": 0,
            "speed_readings_replaced": 0,
        }

    def admit(self, frame: Frame) -> Frame | None:
        timestamp_s = float(frame.timestamp_s)
        if not math.isfinite(timestamp_s) or (
            self.last_timestamp_s is not None and timestamp_s <= self.last_timestamp_s
        ):
            return self._skip(
                frame,
                "frames_bad_timestamp",
                f"timestamp {timestamp_s} s is not "
                f"after the previous frame's {self.last_timestamp_s} s",
            )
        shape = tuple(frame.image.shape)
        if self.image_shape is not None and shape != self.image_shape:
            return self._skip(
                frame, "frames_bad_image", f"image is {shape}, the scene's first {self.image_shape}"
            )
        if not bool(frame.image.isfinite().all()):
            return self._skip(frame, "frames_bad_image", "image holds non-finite pixels")
        self.image_shape = shape
        self.last_timestamp_s = timestamp_s
        speed_mps = float(frame.speed_mps)
        if math.isfinite(speed_mps) and 0.0 <= speed_mps <= self.max_speed_mps:
            self.last_valid_speed_mps = speed_mps
            return frame
        held = self.last_valid_speed_mps if self.last_valid_speed_mps is not None else 0.0
        self.counts["speed_readings_replaced"] += 1
        log.warning(
            "frame %d: speed reading %r m/s is implausible (limit %.1f); holding %.3f m/s",
            frame.index,
            frame.speed_mps,
            self.max_speed_mps,
            held,
        )
        return replace(frame, speed_mps=held)

    def _skip(self, frame: Frame, counter: str, reason: str) -> None:
        self.counts[counter] += 1
        self.last_skip_reason = counter.removeprefix("frames_")
        log.warning("skipping frame %d: %s", frame.index, reason)
        return None

    def state_dict(self) -> dict:
        return {
            "last_timestamp_s": self.last_timestamp_s,
            "last_valid_speed_mps": self.last_valid_speed_mps,
            "image_shape": None if self.image_shape is None else list(self.image_shape),
            "counts": dict(self.counts),
        }

    def load_state_dict(self, state: dict) -> None:
        self.last_timestamp_s = state["last_timestamp_s"]
        self.last_valid_speed_mps = state["last_valid_speed_mps"]
        shape = state["image_shape"]
        self.image_shape = None if shape is None else tuple(int(s) for s in shape)
        self.counts = {k: int(v) for k, v in state["counts"].items()}
