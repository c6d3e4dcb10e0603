"""Choosing which frames of a recorded sequence a scene uses."""

from __future__ import annotations

import numpy as np


def select_frames(
    count: int, first_frame: int = 0, last_frame: int | None = None, stride: int = 1
) -> np.ndarray:
    """(M,) int64 frame numbers first_frame, first_frame + stride, ... <= last_frame (inclusive;
    None: the last of the `count` frames), for a sequence of `count` frames."""
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    last = count - 1 if last_frame is None else int(last_frame)
    if not 0 <= first_frame < count:
        raise ValueError(f"first_frame {first_frame} outside the sequence's frames 0-{count - 1}")
    if not first_frame <= last < count:
        raise ValueError(
            f"last_frame {last_frame} must lie in {first_frame}-{count - 1} (first_frame to "
            "the sequence's last frame)"
        )
    return np.arange(first_frame, last + 1, stride, dtype=np.int64)
