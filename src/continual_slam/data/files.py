"""Reading dataset files strictly: errors that name the file, tables, images.

Every loader reports a missing or malformed file with `DatasetFormatError` (its message names the
file, and the line where there is one). A single image that cannot be decoded raises
`CorruptImageError`, which the online loop treats as "skip this frame, warn and count it".
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from continual_slam.errors import InputFileError


class DatasetFormatError(InputFileError):
    """A dataset file that is missing or malformed; the message names the file (and line)."""


class CorruptImageError(DatasetFormatError):
    """One image of a scene that cannot be decoded (the scene itself is usable)."""


def read_number_rows(path: Path, columns: int) -> np.ndarray:
    """(rows, columns) float64 table of a whitespace-separated text file; blank lines skipped."""
    if not path.is_file():
        raise DatasetFormatError(f"{path} not found")
    rows = []
    for line_number, line in enumerate(path.read_text().splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if len(words) != columns:
            raise DatasetFormatError(
                f"{path}, line {line_number}: expected {columns} number(s), got {len(words)}"
            )
        try:
            values = [float(word) for word in words]
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: not a number in {line.strip()!r}"
            ) from None
        if not all(np.isfinite(values)):
            raise DatasetFormatError(f"{path}, line {line_number}: non-finite value")
        rows.append(values)
    return np.asarray(rows, np.float64).reshape(len(rows), columns)


def check_increasing(times: np.ndarray, path: Path, first_line: int = 1) -> None:
    """Raise naming the line of `path` where the timestamps stop increasing strictly."""
    steps = np.diff(np.asarray(times, np.float64))
    if (steps <= 0).any():
        line = int(np.flatnonzero(steps <= 0)[0]) + 1 + first_line
        raise DatasetFormatError(f"{path}, line {line}: timestamps must increase")


def to_rgb_float(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 RGB in [0, 1] from an OpenCV image (BGR, BGRA or grayscale; 8/16 bit)."""
    scale = 65535.0 if image.dtype == np.uint16 else 255.0
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    else:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    return image.astype(np.float32) / np.float32(scale)


def read_raw_image(path: Path) -> np.ndarray:
    """The image file as OpenCV decodes it, unchanged (e.g. a single-channel Bayer mosaic)."""
    if not path.is_file():
        raise CorruptImageError(f"image {path} not found")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise CorruptImageError(f"cannot decode image {path}")
    return image


def read_rgb_image(path: Path, expected_size: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W, 3) float32 RGB in [0, 1]; grayscale is replicated to three channels.

    With expected_size (height, width), an image of another size is a CorruptImageError (a
    scene's images share one size)."""
    image = to_rgb_float(read_raw_image(path))
    check_image_size(image, expected_size, path)
    return image


def check_image_size(image: np.ndarray, expected_size: tuple[int, int] | None, path: Path) -> None:
    """CorruptImageError naming `path` when the (H, W, ...) image is not `expected_size`."""
    if expected_size is not None and tuple(image.shape[:2]) != tuple(expected_size):
        raise CorruptImageError(
            f"{path} is {image.shape[1]}x{image.shape[0]}, the scene's images are "
            f"{expected_size[1]}x{expected_size[0]}"
        )
