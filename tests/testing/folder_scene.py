"""Tiny scene folders in the documented layout of continual_slam.data.folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

FX, FY, CX, CY = 40.0, 42.0, 15.0, 9.5
HEIGHT, WIDTH = 20, 32
INTRINSICS = f"fx: {FX}\nfy: {FY}\ncx: {CX}\ncy: {CY}\nwidth: {WIDTH}\nheight: {HEIGHT}\n"
SPEED_CSV = "timestamp_s,speed_mps\n0.0,0.0\n0.25,1.0\n0.5,3.0\n"


def ramp_image(frame: int) -> np.ndarray:
    """(H, W) uint8: 5 x + 10 frame, a horizontal ramp that moves with the frame."""
    return ((np.arange(WIDTH)[None].repeat(HEIGHT, 0) * 5 + 10 * frame) % 256).astype(np.uint8)


def write_folder(
    root: Path,
    count: int = 4,
    intrinsics: str | None = INTRINSICS,
    times: str | None = None,
    speed: str | None = SPEED_CSV,
    poses: str | None = None,
    image_at: Callable[[int], np.ndarray] = ramp_image,
) -> Path:
    """A scene folder in the documented layout; frame i is image_at(i) (default: a ramp offset
    by 10 i), the times 0, 0.1, 0.2, ... s; a stray text file sits among the images."""
    (root / "images").mkdir(parents=True)
    for i in range(count):
        cv2.imwrite(str(root / "images" / f"cam_{i:04d}.png"), image_at(i))
    (root / "images" / "notes.txt").write_text("not an image")
    if intrinsics is not None:
        (root / "intrinsics.yaml").write_text(intrinsics)
    if times is None:
        times = "".join(f"{0.1 * i:.3f}\n" for i in range(count))
    (root / "times.txt").write_text(times)
    if speed is not None:
        (root / "speed.csv").write_text(speed)
    if poses is not None:
        (root / "poses.txt").write_text(poses)
    return root
