"""A scene from a video file: anything OpenCV's VideoCapture decodes (mp4, avi, mkv, ...).

The video is decoded once when the scene is built, to count its frames and read their
timestamps; frames are then decoded again in order as the online loop asks for them (a request
for an earlier frame reopens the file). Intrinsics come from a YAML file as for `dataset=folder`,
the speed from a CSV on the video's clock or a constant, the ground truth optionally from a KITTI
poses file with one pose per video frame.
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import torch

from continual_slam.data.files import (
    CorruptImageError,
    DatasetFormatError,
    to_rgb_float,
)
from continual_slam.data.folder import read_ground_truth, read_intrinsics, speeds_at
from continual_slam.data.frame_range import select_frames
from continual_slam.data.resize import ImageFit
from continual_slam.data.scene import SceneDataset
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

log = logging.getLogger(__name__)

TIME_SOURCES = ("container", "fps")


@DATASETS.register("video")
class VideoScene(SceneDataset):
    """One scene from a video file; items are Frames in the video's order.

    - `path`: the video file. The side files' paths are relative to its folder.
    - `intrinsics`: a YAML file of fx, fy, cx, cy (pixels at the video's frame size; optional
      width, height, checked).
    - `times`: "container" (each frame's position in the file, CAP_PROP_POS_MSEC, rounded to
      the microsecond) or "fps" (frame i at i / fps; fps=None takes the container's rate).
    - `speed`: a CSV of "timestamp_s,speed_mps" rows on the video's clock, interpolated to the
      frames' times; or None with a constant `speed_mps`.
    - `poses`: optional KITTI poses, one per video frame.
    - `height` / `width`: the output size (None: the video's); `resize_policy`: "resize" or
      "crop".
    - `environment`: the domain label; `scene_name`: None for the file's stem.
    - `first_frame`, `last_frame` (inclusive), `stride`: the frames used.

    A video that stops decoding part-way ends the scene there (the frames before it are used,
    `frames_undecodable` says how many the container announced beyond them, and a warning).
    A frame of another size than the first (the decoded image's, or for MJPEG its own JPEG
    header's: OpenCV scales such frames to the first size) is a corrupt image, skipped and
    counted as the online loop counts them (frames_bad_image).
    """

    def __init__(
        self,
        path: str | Path,
        intrinsics: str = "intrinsics.yaml",
        times: str = "container",
        fps: float | None = None,
        speed: str | None = "speed.csv",
        speed_mps: float | None = None,
        poses: str | None = None,
        height: int | None = None,
        width: int | None = None,
        resize_policy: str = "resize",
        environment: str = "own_camera",
        scene_name: str | None = None,
        first_frame: int = 0,
        last_frame: int | None = None,
        stride: int = 1,
    ) -> None:
        if isinstance(path, int) or str(path).isdigit():
            raise ValueError(
                f"dataset=video reads video files, got camera index {path}: a live camera is "
                "read by the live session (`cslam live --camera N`)"
            )
        self.path = Path(path).expanduser()
        if not self.path.is_file():
            raise DatasetFormatError(f"video file {self.path} not found")
        if times not in TIME_SOURCES:
            raise ValueError(f"times must be one of {', '.join(TIME_SOURCES)}, got {times!r}")
        self.environment = environment
        self.scene_name = scene_name or self.path.stem
        all_times_s, self.native_size, container_fps, announced = self._scan()
        count = len(all_times_s)
        sizes = jpeg_frame_sizes(self.path)
        #: each frame's own (H, W) where the bitstream tells it (MJPEG), else None
        self.frame_sizes = sizes if sizes is not None and len(sizes) == count else None
        self.frames_undecodable = warn_if_truncated(self.path, announced, count)
        if times == "fps":
            rate = container_fps if fps is None else float(fps)
            if not rate > 0:
                raise DatasetFormatError(f"{self.path}: no frame rate in the container; give fps")
            all_times_s = np.arange(count) / rate
        steps_s = np.diff(all_times_s)
        if (steps_s <= 0).any():
            frame = int(np.flatnonzero(steps_s <= 0)[0]) + 1
            raise DatasetFormatError(
                f"{self.path}: frame {frame}'s timestamp {all_times_s[frame]} s is not after frame "
                f"{frame - 1}'s ({all_times_s[frame - 1]} s); times=fps uses a constant rate"
            )
        self.frame_numbers = select_frames(count, first_frame, last_frame, stride)
        self.times_s = all_times_s[self.frame_numbers]
        self.speeds_mps, self.speed_source_description = self._speeds(speed, speed_mps)
        self.ground_truth_T_world_cam = None
        if poses is not None:
            expected = f"{self.path} {count} frames"
            T_world_cam = read_ground_truth(self._side_file(poses), count, expected)
            self.ground_truth_T_world_cam = T_world_cam[self.frame_numbers]
        K_native, declared_size = read_intrinsics(self._side_file(intrinsics))
        if declared_size is not None and declared_size != self.native_size:
            raise DatasetFormatError(
                f"{self._side_file(intrinsics)} is for {declared_size[1]}x{declared_size[0]} "
                f"frames, but {self.path} is {self.native_size[1]}x{self.native_size[0]}"
            )
        size = (
            int(height) if height is not None else self.native_size[0],
            int(width) if width is not None else self.native_size[1],
        )
        self.fit = ImageFit(self.native_size, size, resize_policy)
        self.K = self.fit.intrinsics(torch.as_tensor(K_native)).float()
        self._capture: cv2.VideoCapture | None = None
        self._next_frame = 0

    def _side_file(self, name: str) -> Path:
        path = Path(name).expanduser()
        return path if path.is_absolute() else self.path.parent / path

    def _open(self) -> cv2.VideoCapture:
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            raise DatasetFormatError(f"OpenCV cannot open the video {self.path}")
        return capture

    def _scan(self) -> tuple[np.ndarray, tuple[int, int], float, int]:
        """Decode every frame once: (times_s (N,) from the container, (H, W), the container's
        frame rate, the frame count it announces)."""
        capture = self._open()
        announced = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        container_fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        times_s, size = [], None
        while True:
            ok, image = capture.read()
            if not ok:
                break
            times_s.append(capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
            size = size or tuple(image.shape[:2])
        capture.release()
        # the container's milliseconds carry floating-point noise (700.0000000000001)
        times_s = np.round(np.asarray(times_s, dtype=np.float64), 6)
        if size is None:
            raise DatasetFormatError(f"{self.path}: no frame decodes (not a video, or empty)")
        return times_s, size, container_fps, announced

    def _speeds(self, speed: str | None, speed_mps: float | None) -> tuple[np.ndarray, str]:
        if (speed is None) == (speed_mps is None):
            raise ValueError(
                "give speed (a CSV beside the video) or a constant speed_mps, exactly one: "
                "dataset.speed=null dataset.speed_mps=... uses the constant"
            )
        path = None if speed is None else self._side_file(speed)
        return speeds_at(self.times_s, path, speed_mps, "frames")

    def __len__(self) -> int:
        return len(self.frame_numbers)

    def __getitem__(self, index: int) -> Frame:
        index = self.position(index)
        wanted = int(self.frame_numbers[index])
        if self._capture is None or wanted < self._next_frame:
            if self._capture is not None:
                self._capture.release()
            self._capture, self._next_frame = self._open(), 0
        while self._next_frame < wanted:  # frames left out by the range or stride
            if not self._capture.grab():
                raise CorruptImageError(f"{self.path}: frame {self._next_frame} does not decode")
            self._next_frame += 1
        ok, image = self._capture.read()
        self._next_frame += 1
        if not ok:
            raise CorruptImageError(f"{self.path}: frame {wanted} does not decode")
        height, width = image.shape[:2]
        if (height, width) == tuple(self.native_size) and self.frame_sizes is not None:
            # OpenCV's FFmpeg backend scales a frame whose size changed to the first frame's
            height, width = self.frame_sizes[wanted]
        if (height, width) != tuple(self.native_size):
            raise CorruptImageError(
                f"{self.path}: frame {wanted} is {width}x{height}, the video's frames are "
                f"{self.native_size[1]}x{self.native_size[0]}"
            )
        return self.make_frame(index, self.fit.image(to_rgb_float(image)))

    def __getstate__(self) -> dict:
        """Without the open capture (DataLoader workers open their own)."""
        return {**self.__dict__, "_capture": None, "_next_frame": 0}


def warn_if_truncated(path: Path, announced: int, decoded: int) -> int:
    """The frames the container announces beyond those that decode, with a warning if any."""
    missing = max(announced - decoded, 0)
    if missing:
        log.warning(
            "%s: the container announces %d frames, %d decode; using those",
            path,
            announced,
            decoded,
        )
    return missing


def jpeg_frame_sizes(path: Path) -> list[tuple[int, int]] | None:
    """Each frame's (H, W) from its own JPEG header where every packet of the video is a JPEG
    (MJPEG); None for other codecs (or when OpenCV cannot hand over raw packets). OpenCV's
    FFmpeg backend decodes a frame whose size changed mid-stream at the first frame's size,
    so only the bitstream tells."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not capture.isOpened() or not capture.set(cv2.CAP_PROP_FORMAT, -1):
            return None
        sizes = []
        while True:
            ok, packet = capture.read()
            if not ok:
                return sizes or None
            size = jpeg_size(packet.tobytes() if packet is not None else b"")
            if size is None:
                return None
            sizes.append(size)
    finally:
        capture.release()


#: JPEG start-of-frame markers (baseline, progressive, lossless, ...; not DHT, JPG, DAC)
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(H, W) from a JPEG's start-of-frame header, or None when `data` is not a JPEG."""
    if data[:2] != b"\xff\xd8":
        return None
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            return None
        marker = data[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD7:  # no length
            position += 2
            continue
        length = int.from_bytes(data[position + 2 : position + 4], "big")
        if marker in _SOF_MARKERS and position + 9 <= len(data):
            height = int.from_bytes(data[position + 5 : position + 7], "big")
            width = int.from_bytes(data[position + 7 : position + 9], "big")
            return height, width
        position += 2 + length
    return None
