"""A scene's per-frame pictures for the viewer (`outputs.frames=true`): under
`scenes/<scene>/frames/`, `<frame index>_image.jpg` (the networks' input of every used frame) and
`<frame index>_depth.jpg` (the odometry learner's depth of that frame as a colour map, written
when the adapted triplet's target frame has it). Each file is written atomically, so a killed
run keeps whole files only; `cslam view` shows them beside the 3D scene
(`continual_slam.viewer`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.evaluation.overlay import depth_panel

FRAMES_DIR = "frames"
IMAGE_SUFFIX = "_image.jpg"
DEPTH_SUFFIX = "_depth.jpg"
JPEG_QUALITY = 85


def image_path(scene_folder: Path, frame_index: int) -> Path:
    return Path(scene_folder) / FRAMES_DIR / f"{frame_index:06d}{IMAGE_SUFFIX}"


def depth_path(scene_folder: Path, frame_index: int) -> Path:
    return Path(scene_folder) / FRAMES_DIR / f"{frame_index:06d}{DEPTH_SUFFIX}"


def write_frame_image(scene_folder: Path, frame_index: int, image_rgb: np.ndarray) -> None:
    """image_rgb: (H, W, 3) float in [0, 1]."""
    bgr = cv2.cvtColor((np.clip(image_rgb, 0, 1) * 255).astype(np.uint8), cv2.COLOR_RGB2BGR)
    _write_jpeg(image_path(scene_folder, frame_index), bgr)


def write_depth_image(scene_folder: Path, frame_index: int, depth_m: np.ndarray) -> None:
    """depth_m: (H, W) metres, drawn as `overlay.depth_panel`'s inverse-depth colour map."""
    depth_m = np.asarray(depth_m)
    _write_jpeg(depth_path(scene_folder, frame_index), depth_panel(depth_m, depth_m.shape))


def read_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a frame picture."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{path} is not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _write_jpeg(path: Path, bgr: np.ndarray) -> None:
    ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise RuntimeError(f"could not encode {path.name}")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data.tobytes())
