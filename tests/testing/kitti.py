"""KITTI odometry fixtures in the official layout, with known values."""

from pathlib import Path

import cv2
import numpy as np

FX, FY, CX, CY = 50.0, 48.0, 15.5, 10.25
HEIGHT, WIDTH = 20, 32


def projection(fx=FX, fy=FY, cx=CX, cy=CY, tx=0.0) -> str:
    return " ".join(f"{v:.6e}" for v in [fx, 0, cx, tx, 0, fy, cy, 0, 0, 0, 1, 0])


def write_sequence(
    root: Path,
    count: int = 4,
    camera: str = "image_0",
    calib: str | None = None,
    times: str | None = None,
    speeds: str | None = None,
    poses: str | None = None,
    step_m: float = 1.0,
    dt_s: float = 0.1,
    sequence_name: str = "03",
) -> Path:
    """A tiny sequence in the official layout; images hold a known ramp per frame."""
    sequence = root / "sequences" / sequence_name
    (sequence / camera).mkdir(parents=True)
    for i in range(count):
        ramp = (np.arange(WIDTH)[None].repeat(HEIGHT, 0) * 7 + 10 * i) % 256
        image = ramp.astype(np.uint8)
        if camera == "image_2":
            image = np.stack([image, 255 - image, np.full_like(image, 40)], -1)  # BGR
        cv2.imwrite(str(sequence / camera / f"{i:06d}.png"), image)
    if calib is None:
        calib = f"P0: {projection()}\nP1: {projection(tx=-20.0)}\n"
    (sequence / "calib.txt").write_text(calib)
    if times is None:
        times = "".join(f"{i * dt_s:.6e}\n" for i in range(count))
    (sequence / "times.txt").write_text(times)
    if speeds is not None:
        (sequence / "speed.txt").write_text(speeds)
    if poses is None:
        poses = "".join(f"1 0 0 0 0 1 0 0 0 0 1 {i * step_m}\n" for i in range(count))
    (root / "poses").mkdir()
    (root / "poses" / f"{sequence_name}.txt").write_text(poses)
    return sequence
