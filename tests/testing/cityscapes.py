"""Tiny Cityscapes snippets in the official layout, with known pixels, speeds, times and camera."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np

NATIVE_HEIGHT, NATIVE_WIDTH = 32, 64
FX, FY, U0, V0 = 40.0, 41.0, 31.5, 15.0
FIRST_NS = 1_434_000_000_123_456_789  # beyond float64's integer precision, like real stamps
DT_NS = 58_823_529  # about 17 Hz, the Cityscapes frame rate


def native_image_bgr(frame_number: int) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the blue channel is 7 * row + frame number, a per-row ramp."""
    rows = (np.arange(NATIVE_HEIGHT)[:, None] * 7 + frame_number) % 256
    blue = np.broadcast_to(rows, (NATIVE_HEIGHT, NATIVE_WIDTH)).astype(np.uint8)
    return np.stack([blue, 255 - blue, np.full_like(blue, 40)], -1)


def speed_mps(frame_number: int) -> float:
    return 5.0 + 0.5 * frame_number


def write_snippet(
    root: Path,
    city: str = "aachen",
    sequence: str = "000000",
    frame_numbers: Sequence[int] = range(5),
    split: str = "train",
    camera_frame: int | None = None,
    first_ns: int = FIRST_NS,
    image_bgr: Callable[[int], np.ndarray] = native_image_bgr,
) -> list[str]:
    """Images (image_bgr of the frame number), vehicle JSONs, timestamps and one camera JSON
    (default: the snippet's 20th frame, or its last when shorter); returns the frames' stems
    CITY_SEQ_FRAME."""
    folders = {
        kind: root / kind / split / city
        for kind in ("leftImg8bit_sequence", "vehicle_sequence", "timestamp_sequence", "camera")
    }
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)
    stems = [f"{city}_{sequence}_{n:06d}" for n in frame_numbers]
    for i, (number, stem) in enumerate(zip(frame_numbers, stems, strict=True)):
        image_path = folders["leftImg8bit_sequence"] / f"{stem}_leftImg8bit.png"
        cv2.imwrite(str(image_path), image_bgr(number))
        vehicle = {
            "gpsHeading": 180.0,
            "gpsLatitude": 50.78,
            "gpsLongitude": 6.08,
            "outsideTemperature": 19.5,
            "speed": speed_mps(number),
            "yawRate": 0.01,
        }
        (folders["vehicle_sequence"] / f"{stem}_vehicle.json").write_text(json.dumps(vehicle))
        timestamp_path = folders["timestamp_sequence"] / f"{stem}_timestamp.txt"
        timestamp_path.write_text(f"{first_ns + i * DT_NS}\n")
    if camera_frame is None:
        camera_frame = list(frame_numbers)[min(19, len(stems) - 1)]
    camera = {
        "extrinsic": {"baseline": 0.22, "pitch": 0.05, "roll": 0.0, "x": 1.7, "y": 0.1, "yaw": 0.0},
        "intrinsic": {"fx": FX, "fy": FY, "u0": U0, "v0": V0},
    }
    camera_path = folders["camera"] / f"{city}_{sequence}_{camera_frame:06d}_camera.json"
    camera_path.write_text(json.dumps(camera))
    return stems
