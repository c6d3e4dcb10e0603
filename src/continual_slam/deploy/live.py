"""Feeding a live session from a video file or a camera, with a running status (`cslam live`).

`video_frames` and `camera_frames` yield (RGB uint8 image, timestamp_s) pairs; `run_live` hands
them to a `ContinualSLAM` session as one scene and reports a `LiveStatus` after every step.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from continual_slam.data.files import DatasetFormatError
from continual_slam.data.folder import read_intrinsics, read_speed_csv
from continual_slam.data.video import jpeg_frame_sizes, warn_if_truncated
from continual_slam.deploy.session import ContinualSLAM, StepResult

log = logging.getLogger(__name__)


@dataclass
class LiveStatus:
    """The scene so far: frames handed over, used, skipped and adapted on; the rate of the last
    ten steps (frames per second) and the last step's latency (s)."""

    frames: int = 0
    used: int = 0
    skipped: int = 0
    adapted: int = 0
    frames_per_second: float = 0.0
    latency_s: float = 0.0

    def line(self) -> str:
        return (
            f"{self.frames} frames ({self.frames_per_second:.2f}/s, pose latency "
            f"{self.latency_s * 1000:.0f} ms): {self.used} used, {self.skipped} skipped, "
            f"{self.adapted} adapted"
        )


def video_frames(path: Path) -> Iterator[tuple[np.ndarray, float]]:
    """The frames of a video file in order with their positions in it (s, rounded to the
    microsecond), as `dataset=video` reads them: a frame whose own size differs from the
    first's comes at its size (MJPEG: OpenCV would scale it; the session then skips and counts
    it), and a container that announces more frames than decode is warned about at its end."""
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise DatasetFormatError(f"OpenCV cannot open the video {path}")
    announced = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    sizes = jpeg_frame_sizes(Path(path))
    packets = None  # the raw JPEGs, in step with the frames, once some frame changes size
    if sizes is not None and len(set(sizes)) > 1:
        packets = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        packets.set(cv2.CAP_PROP_FORMAT, -1)
    decoded = 0
    try:
        while True:
            ok, bgr = capture.read()
            if not ok:
                break
            timestamp_s = round(capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0, 6)
            if packets is not None:
                _, packet = packets.read()
                if decoded < len(sizes) and sizes[decoded] != sizes[0]:
                    bgr = cv2.imdecode(packet, cv2.IMREAD_COLOR)
            decoded += 1
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), timestamp_s
        warn_if_truncated(Path(path), announced, decoded)
    finally:
        capture.release()
        if packets is not None:
            packets.release()


def camera_frames(index: int, timeout_s: float = 10.0) -> Iterator[tuple[np.ndarray, float]]:
    """Frames of camera `index` as they arrive, stamped with the monotonic clock (s); a camera
    that cannot be opened, or delivers no frame within `timeout_s`, is an error naming it."""
    capture = cv2.VideoCapture(int(index))
    if not capture.isOpened():
        raise OSError(f"camera {index} cannot be opened")
    try:
        last_frame = time.monotonic()
        while True:
            ok, bgr = capture.read()
            now = time.monotonic()
            if not ok:
                if now - last_frame > timeout_s:
                    raise TimeoutError(f"camera {index} delivered no frame within {timeout_s} s")
                time.sleep(0.01)
                continue
            last_frame = now
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), now
    finally:
        capture.release()


def speed_reader(csv_path: Path | None, speed_mps: float | None) -> Callable[[float], float | None]:
    """The speed at a timestamp: interpolated from a CSV of timestamp_s,speed_mps rows on the
    frames' clock (None outside it: no reading), a constant, or None (no reading at all)."""
    if csv_path is None:
        return lambda timestamp_s: speed_mps
    times_s, speeds_mps = read_speed_csv(Path(csv_path))

    def speed_at(timestamp_s: float) -> float | None:
        if not times_s[0] <= timestamp_s <= times_s[-1]:
            return None
        return float(np.interp(timestamp_s, times_s, speeds_mps))

    return speed_at


def speed_source(csv_path: Path | None, speed_mps: float | None) -> str:
    """Where `speed_reader`'s speeds come from, in the datasets' words (metrics.json's
    `speed_source`)."""
    if csv_path is not None:
        return f"file ({Path(csv_path).name}, interpolated)"
    if speed_mps is not None:
        return f"constant {float(speed_mps)} m/s"
    return "none"


def checked_frames(
    frames: Iterable[tuple[np.ndarray, float]], intrinsics_path: Path
) -> Iterator[tuple[np.ndarray, float]]:
    """`frames` with the first one read now and checked, with the intrinsics file, before
    anything else is built: a source that cannot deliver, an intrinsics file that cannot be
    read or that is for another frame size is an error naming it."""
    _, declared_size = read_intrinsics(Path(intrinsics_path))
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise DatasetFormatError("the source delivered no frame")
    _check_frame_size(intrinsics_path, declared_size, tuple(first[0].shape[:2]))
    return itertools.chain([first], iterator)


def _check_frame_size(
    intrinsics_path: Path, declared_size: tuple[int, int] | None, native_size: tuple[int, int]
) -> None:
    if declared_size is not None and declared_size != native_size:
        raise DatasetFormatError(
            f"{intrinsics_path} is for {declared_size[1]}x{declared_size[0]} frames, "
            f"the source delivers {native_size[1]}x{native_size[0]}"
        )


def run_live(
    session: ContinualSLAM,
    frames: Iterable[tuple[np.ndarray, float]],
    intrinsics_path: Path,
    image_size: tuple[int, int],
    speed_at: Callable[[float], float | None],
    environment: str = "own_camera",
    name: str | None = None,
    ground_truth_T_world_cam: np.ndarray | None = None,
    on_step: Callable[[StepResult, LiveStatus], None] | None = None,
    speed_description: str = "step() argument",
) -> dict:
    """One scene of `frames` through the session (ended on Ctrl-C too, saving it); returns the
    scene's metrics. The intrinsics file (as dataset=folder's) is for the frames' size;
    speed_description: where `speed_at` reads (`speed_source`), for metrics.json."""
    K_native, declared_size = read_intrinsics(Path(intrinsics_path))
    status, step_times = LiveStatus(), []
    started = False
    try:
        for image, timestamp_s in frames:
            if not started:
                native_size = tuple(image.shape[:2])
                _check_frame_size(intrinsics_path, declared_size, native_size)
                session.start_scene(
                    environment,
                    K_native,
                    image_size,
                    native_size=native_size,
                    name=name,
                    ground_truth_T_world_cam=ground_truth_T_world_cam,
                    speed_source=speed_description,
                )
                started = True
            result = session.step(image, timestamp_s, speed_at(timestamp_s))
            step_times = [*step_times[-9:], time.perf_counter()]
            status.frames += 1
            status.used += result.used
            status.skipped += not result.used
            status.adapted += result.adapted
            status.latency_s = result.seconds
            if len(step_times) > 1:
                status.frames_per_second = (len(step_times) - 1) / (step_times[-1] - step_times[0])
            if on_step is not None:
                on_step(result, status)
    except KeyboardInterrupt:
        log.info("interrupted after %d frames: the scene so far is written", status.frames)
    if not started:
        raise DatasetFormatError("the source delivered no frame")
    return session.end_scene()
