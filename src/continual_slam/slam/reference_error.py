"""The scene's own photometric yardstick: a running median of its odometry steps' warp error.

What a correct warp looks like depends on the images, the resolution and how well the networks
are trained; the odometry step between two consecutive used frames is warped with the same depth
and PoseNet as a loop, so its error tells a loop's verifier what "explained" means right now.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from continual_slam.slam.base import check_settings, check_state


class OdometryErrorReference:
    """Median of the last ``window`` odometry-step photometric errors (SSIM + L1 mix)."""

    def __init__(self, window: int = 20) -> None:
        if window < 1:
            raise ValueError(f"the reference window must hold at least 1 error, got {window}")
        self.window = window
        self.reset()

    def reset(self) -> None:
        self._errors: deque[float] = deque(maxlen=self.window)

    def __len__(self) -> int:
        return len(self._errors)

    def add(self, error: float) -> None:
        """One odometry step's mean photometric error; non-finite values are ignored."""
        if np.isfinite(error):
            self._errors.append(float(error))

    def value(self) -> float | None:
        """The median of the held errors, None before the first one."""
        return float(np.median(self._errors)) if self._errors else None

    def state_dict(self) -> dict:
        return {
            "type": type(self).__name__,
            "settings": {"window": self.window},
            "errors": list(self._errors),
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, type(self).__name__, ("settings", "errors"))
        check_settings(type(self).__name__, state["settings"], {"window": self.window})
        self._errors = deque((float(e) for e in state["errors"]), maxlen=self.window)
