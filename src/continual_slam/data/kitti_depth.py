"""KITTI's annotated depth maps (the depth benchmark's ground truth), per KITTI raw drive.

Layout (DEPTH_ROOT: the benchmark's train/ or val/ folder)::

    DEPTH_ROOT/2011_09_30_drive_0020_sync/proj_depth/groundtruth/image_02/0000000005.png

One 16-bit PNG per raw frame of the left colour camera: depth in metres = value / 256, value 0 =
no measurement. The first and last 5 frames of each drive have no file.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from continual_slam.data.files import DatasetFormatError
from continual_slam.data.kitti_raw import RawDrive

EXPECTED = "expected the single-channel 16-bit PNG of KITTI's annotated depth"


def kitti_depth_path(depth_root: str | Path, drive: RawDrive, raw_frame: int) -> Path:
    """The annotated depth PNG of one raw frame of `drive` (camera image_02) under depth_root."""
    folder = Path(depth_root).expanduser() / drive.folder_name / "proj_depth" / "groundtruth"
    return folder / "image_02" / f"{raw_frame:010d}.png"


def read_kitti_depth_png(path: str | Path) -> np.ndarray:
    """(H, W) float32 depth in metres of one annotated depth PNG; NaN: no measurement."""
    path = Path(path)
    if not path.is_file():
        raise DatasetFormatError(f"depth file {path} not found")
    value = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if value is None:
        raise DatasetFormatError(f"cannot decode {path}, {EXPECTED}")
    if value.ndim != 2:
        raise DatasetFormatError(f"{path} has {value.shape[2]} channels, {EXPECTED}")
    if value.dtype != np.uint16:
        raise DatasetFormatError(f"{path} is {value.dtype.itemsize * 8}-bit, {EXPECTED}")
    depth_m = value.astype(np.float32) / np.float32(256.0)
    depth_m[value == 0] = np.nan
    return depth_m
