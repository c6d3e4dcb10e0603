"""Pictures of a run: per used frame the input, the predicted depth and the path so far, side by
side, collected as image files while the scene runs and joined into overlay.mp4 at its end.

The frames are files first so that a killed run keeps them: the resumed scene adds the rest and
its end writes the whole video (one video frame per used frame, in frame order).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np

FRAMES_DIR = "overlay_frames"
VIDEO_FILE = "overlay.mp4"


def depth_panel(depth_m: np.ndarray | None, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 BGR colour map of inverse depth (near: bright), each map normalised by
    its own 95th percentile; a grey panel before the first depth map."""
    height, width = size
    if depth_m is None:
        return np.full((height, width, 3), 64, np.uint8)
    inverse = 1.0 / np.maximum(np.asarray(depth_m, np.float64), 1e-6)
    scaled = np.clip(inverse / max(np.percentile(inverse, 95), 1e-12), 0.0, 1.0)
    colours = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_MAGMA)
    return cv2.resize(colours, (width, height), interpolation=cv2.INTER_NEAREST)


def path_panel(
    estimate_xz: np.ndarray, truth_xz: np.ndarray | None, size: tuple[int, int]
) -> np.ndarray:
    """(H, W, 3) uint8 BGR top-down view (x right, z up) of the estimated path (orange) and the
    ground truth (white) so far, at one scale that fits both; the current position a dot."""
    height, width = size
    panel = np.zeros((height, width, 3), np.uint8)
    paths = [p for p in (estimate_xz, truth_xz) if p is not None and len(p)]
    if not paths:
        return panel
    points = np.concatenate(paths)
    low, high = points.min(axis=0), points.max(axis=0)
    scale = 0.9 * min(width, height) / max(float((high - low).max()), 1.0)
    centre = (low + high) / 2

    def pixels(xz: np.ndarray) -> np.ndarray:
        u = width / 2 + (xz[:, 0] - centre[0]) * scale
        v = height / 2 - (xz[:, 1] - centre[1]) * scale
        return np.stack([u, v], axis=1).round().astype(np.int32)

    if truth_xz is not None and len(truth_xz) > 1:
        cv2.polylines(panel, [pixels(truth_xz)], False, (255, 255, 255), 1, cv2.LINE_AA)
    if len(estimate_xz) > 1:
        cv2.polylines(panel, [pixels(estimate_xz)], False, (0, 140, 255), 1, cv2.LINE_AA)
    u, v = pixels(estimate_xz[-1:])[0]
    cv2.circle(panel, (int(u), int(v)), 2, (0, 140, 255), -1)
    return panel


def overlay_image(
    image_rgb: np.ndarray,
    depth_m: np.ndarray | None,
    estimate_xz: np.ndarray,
    truth_xz: np.ndarray | None,
) -> np.ndarray:
    """(H, 3W, 3) uint8 BGR: the (H, W, 3) RGB input in [0, 1], its depth, the path so far."""
    size = image_rgb.shape[:2]
    frame = cv2.cvtColor((np.clip(image_rgb, 0, 1) * 255).astype(np.uint8), cv2.COLOR_RGB2BGR)
    return np.concatenate(
        [frame, depth_panel(depth_m, size), path_panel(estimate_xz, truth_xz, size)], axis=1
    )


def add_overlay_frame(scene_folder: Path, frame_index: int, image_bgr: np.ndarray) -> None:
    """Store one video frame under scene_folder/overlay_frames/ (named by its frame index)."""
    folder = Path(scene_folder) / FRAMES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / f"{frame_index:06d}.png"), image_bgr)


def write_overlay_video(scene_folder: Path, fps: float = 10.0) -> int:
    """Join the scene's stored frames, in frame order, into overlay.mp4 and remove them;
    returns the number of video frames (0: none stored, no video written)."""
    folder = Path(scene_folder) / FRAMES_DIR
    paths = sorted(folder.glob("*.png")) if folder.is_dir() else []
    if not paths:
        return 0
    first = cv2.imread(str(paths[0]))
    height, width = first.shape[:2]
    target = Path(scene_folder) / VIDEO_FILE
    partial = target.with_suffix(".partial.mp4")
    writer = cv2.VideoWriter(str(partial), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot write {partial}")
    for path in paths:
        writer.write(cv2.imread(str(path)))
    writer.release()
    partial.replace(target)
    shutil.rmtree(folder)
    return len(paths)


def last_video_frame(video_path: Path) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the last frame of a video (of overlay.mp4: the whole path)."""
    capture = cv2.VideoCapture(str(video_path))
    if not capture.isOpened():
        raise OSError(f"OpenCV cannot open {video_path}")
    last = None
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        last = frame
    capture.release()
    if last is None:
        raise ValueError(f"{video_path}: no frame could be decoded")
    return last
