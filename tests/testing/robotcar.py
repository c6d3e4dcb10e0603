"""Tiny Oxford RobotCar traversals in the official layout, with known colours, speeds and poses."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

TRAVERSAL = "2015-08-12-15-04-18"
HEIGHT, WIDTH = 8, 12  # mosaic size
FX, FY, CX, CY = 10.0, 11.0, 5.5, 3.25
T0_US = 1439391858000000
DT_US = 62500  # 16 Hz
RGB = (200, 100, 30)
INS_HEADER = (
    "timestamp,ins_status,latitude,longitude,altitude,northing,easting,down,utm_zone,"
    "velocity_north,velocity_east,velocity_down,roll,pitch,yaw"
)
RTK_HEADER = (
    "timestamp,latitude,longitude,altitude,northing,easting,down,utm_zone,"
    "velocity_north,velocity_east,velocity_down,roll,pitch,yaw"
)
# The SDK's G_camera_image: image z (forward) is camera x, image x (right) camera y, image y z.
G_CAMERA_IMAGE = "0 0 1 0\n1 0 0 0\n0 1 0 0\n0 0 0 1\n"
NORTHING, EASTING, DOWN = 5735000.0, 620000.0, -110.0
LUT = "models/stereo_narrow_left_distortion_lut.bin"


def gbrg_mosaic(rgb: np.ndarray) -> np.ndarray:
    """(H, W) GBRG mosaic of an (H, W, 3) RGB image: rows G B G B ... / R G R G ..."""
    mosaic = rgb[..., 1].copy()
    mosaic[0::2, 1::2] = rgb[0::2, 1::2, 2]
    mosaic[1::2, 0::2] = rgb[1::2, 0::2, 0]
    return mosaic


def constant_rgb(height: int = HEIGHT, width: int = WIDTH) -> np.ndarray:
    return np.broadcast_to(np.array(RGB, np.uint8), (height, width, 3)).copy()


def frame_times_us(count: int) -> list[int]:
    return [T0_US + i * DT_US for i in range(count)]


def ins_rows(start_us: int, end_us: int, velocity_ned_mps=(3.0, 4.0, 0.0), step_us=20000) -> str:
    rows = []
    for t in range(start_us, end_us + 1, step_us):
        north, east, down = velocity_ned_mps(t) if callable(velocity_ned_mps) else velocity_ned_mps
        rows.append(
            f"{t},INS_SOLUTION_GOOD,51.76,-1.26,110.0,{NORTHING},{EASTING},{DOWN},30U,"
            f"{north},{east},{down},0.0,0.0,0.0\n"
        )
    return "".join(rows)


def rtk_rows(times_us, pose_at) -> str:
    """pose_at(t_us) -> (northing, easting, down, roll, pitch, yaw)."""
    rows = []
    for t in times_us:
        n, e, d, roll, pitch, yaw = pose_at(t)
        rows.append(f"{t},51.76,-1.26,110.0,{n},{e},{d},30U,5.0,0.0,0.0,{roll},{pitch},{yaw}\n")
    return "".join(rows)


def drive_north_mps(speed_mps: float = 5.0):
    return lambda t: (NORTHING + speed_mps * (t - T0_US) * 1e-6, EASTING, DOWN, 0.0, 0.0, 0.0)


def write_traversal(
    root: Path,
    count: int = 6,
    stereo_extrinsics: str = "0 0 0 0 0 0\n",
    ins_extrinsics: str = "-1.7132 0.1181 1.1948 0 0 0\n",
    rtk_pose_at=None,
    rgb_at: Callable[[int], np.ndarray] = lambda i: constant_rgb(),
) -> Path:
    """A tiny traversal in the official layout; image i is the GBRG mosaic of the (H, W, 3)
    RGB rgb_at(i) (default: a constant colour), the LUT the identity at that size."""
    traversal = root / TRAVERSAL
    image_dir = traversal / "stereo" / "centre"
    image_dir.mkdir(parents=True)
    times = frame_times_us(count)
    for i, t in enumerate(times):
        cv2.imwrite(str(image_dir / f"{t}.png"), gbrg_mosaic(rgb_at(i)))
    (traversal / "stereo.timestamps").write_text(
        "".join(f"{t} {1 + i // 4}\n" for i, t in enumerate(times))
    )
    (traversal / "gps").mkdir()
    (traversal / "gps" / "ins.csv").write_text(
        INS_HEADER + "\n" + ins_rows(times[0] - 100000, times[-1] + 100000)
    )
    rtk_times = range(times[0] - 200000, times[-1] + 200001, 100000)
    (traversal / "rtk.csv").write_text(
        RTK_HEADER + "\n" + rtk_rows(rtk_times, rtk_pose_at or drive_north_mps())
    )
    (root / "models").mkdir()
    (root / "models" / "stereo_narrow_left.txt").write_text(
        f"{FX} {FY} {CX} {CY}\n{G_CAMERA_IMAGE}"
    )
    identity_lut(*rgb_at(0).shape[:2]).tofile(root / LUT)
    (root / "extrinsics").mkdir()
    (root / "extrinsics" / "stereo.txt").write_text(stereo_extrinsics)
    (root / "extrinsics" / "ins.txt").write_text(ins_extrinsics)
    return traversal


def identity_lut(height: int = HEIGHT, width: int = WIDTH, shift_x_px: float = 0.0) -> np.ndarray:
    """(2, H * W) SDK table: source x then source y of every pixel, row-major."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    return np.stack([(x + shift_x_px).ravel(), y.ravel()])
