"""Dynamic-object masks from per-frame bounding-box files.

A box file holds one box per line, ``x_min y_min x_max y_max [class] [score]``, in pixels of the
image the detector saw; blank lines and lines starting with ``#`` are ignored. An optional first
line ``# size WIDTH HEIGHT`` gives that image's size when it differs from the training image, so
boxes are rescaled with the image. A missing file means no dynamic objects in that frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import Tensor


def read_box_file(
    path: str | Path,
) -> tuple[list[tuple[float, float, float, float]], tuple[int, int] | None]:
    """Boxes (x_min, y_min, x_max, y_max) and the optional (width, height) they refer to."""
    path = Path(path)
    boxes: list[tuple[float, float, float, float]] = []
    size: tuple[int, int] | None = None
    for line_number, line in enumerate(path.read_text().splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if words[0] == "#":
            if len(words) == 4 and words[1] == "size":
                size = (
                    _parse_int(words[2], path, line_number),
                    _parse_int(words[3], path, line_number),
                )
            continue
        if words[0].startswith("#"):
            continue
        if len(words) < 4:
            raise ValueError(
                f"{path}:{line_number}: expected 'x_min y_min x_max y_max', got {line!r}"
            )
        try:
            x0, y0, x1, y1 = (float(w) for w in words[:4])
        except ValueError:
            raise ValueError(
                f"{path}:{line_number}: box coordinates must be numbers: {line!r}"
            ) from None
        if not all(map(math.isfinite, (x0, y0, x1, y1))) or x1 < x0 or y1 < y0:
            raise ValueError(f"{path}:{line_number}: box must be finite with min <= max: {line!r}")
        boxes.append((x0, y0, x1, y1))
    return boxes, size


def box_file_to_valid_mask(path: str | Path, height: int, width: int) -> Tensor:
    """(1, H, W) float mask: 0 inside any box of the file, 1 elsewhere (all 1 if no file)."""
    path = Path(path)
    mask = torch.ones(1, height, width)
    if not path.exists():
        return mask
    boxes, size = read_box_file(path)
    scale_x, scale_y = (1.0, 1.0) if size is None else (width / size[0], height / size[1])
    for x0, y0, x1, y1 in boxes:
        # pixel i covers [i, i + 1): cover every pixel the box touches
        c0, c1 = max(0, math.floor(x0 * scale_x)), min(width, math.ceil(x1 * scale_x))
        r0, r1 = max(0, math.floor(y0 * scale_y)), min(height, math.ceil(y1 * scale_y))
        mask[:, r0:r1, c0:c1] = 0.0
    return mask


def _parse_int(word: str, path: Path, line_number: int) -> int:
    try:
        value = int(word)
    except ValueError:
        raise ValueError(
            f"{path}:{line_number}: image size must be integers, got {word!r}"
        ) from None
    if value <= 0:
        raise ValueError(f"{path}:{line_number}: image size must be positive, got {value}")
    return value
