"""Videos written from a toy scene, so that the ground truth is known."""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np

from continual_slam.data.toy import ToyScene

HEIGHT, WIDTH, FRAMES, FPS = 32, 64, 8, 10.0


def write_toy_video(folder: Path, fourcc: str = "FFV1", name: str = "drive.mkv") -> Path:
    """The toy scene as a video (and the side files beside it); returns the video's path."""
    toy = ToyScene(num_frames=FRAMES, height=HEIGHT, width=WIDTH, seed=0)
    folder.mkdir(parents=True, exist_ok=True)
    video = folder / name
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*fourcc), FPS, (WIDTH, HEIGHT))
    assert writer.isOpened(), f"OpenCV cannot write {fourcc}"
    for index in range(FRAMES):
        rgb = (toy[index].image.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    writer.release()
    K = np.asarray(toy.K)
    (folder / "intrinsics.yaml").write_text(
        f"fx: {K[0, 0]}\nfy: {K[1, 1]}\ncx: {K[0, 2]}\ncy: {K[1, 2]}\n"
    )
    rows = "".join(
        f"{float(t)!r},{float(v)!r}\n" for t, v in zip(toy.times_s, toy.speeds_mps, strict=True)
    )
    (folder / "speed.csv").write_text("timestamp_s,speed_mps\n" + rows)
    poses = toy.ground_truth_T_world_cam[:, :3, :].reshape(FRAMES, 12)
    np.savetxt(folder / "poses.txt", poses)
    return video


def write_mjpeg_avi(path: Path, frames_bgr: list[np.ndarray], fps: float = FPS) -> Path:
    """An MJPEG AVI whose frames keep their own sizes, as a camera that switched resolution
    mid-stream records them (the headers give the first frame's size). OpenCV's writer refuses
    such frames, so the file is written at the first size and its frame chunks and index are
    replaced by the frames' own JPEGs."""
    height, width = frames_bgr[0].shape[:2]
    fourcc = cv2.VideoWriter_fourcc(*"MJPG")
    writer = cv2.VideoWriter(str(path), cv2.CAP_OPENCV_MJPEG, fourcc, fps, (width, height))
    for _ in frames_bgr:
        writer.write(frames_bgr[0])
    writer.release()
    data = Path(path).read_bytes()
    out = bytearray(data[:12])  # RIFF size AVI
    position = 12
    while position + 8 <= len(data):
        chunk_id = data[position : position + 4]
        size = struct.unpack("<I", data[position + 4 : position + 8])[0]
        if chunk_id == b"LIST" and data[position + 8 : position + 12] == b"movi":
            movi, index = bytearray(b"movi"), bytearray()
            for frame in frames_bgr:
                jpeg = cv2.imencode(".jpg", frame)[1].tobytes()
                index += b"00dc" + struct.pack("<III", 0x10, len(movi), len(jpeg))
                movi += b"00dc" + struct.pack("<I", len(jpeg)) + jpeg + b"\0" * (len(jpeg) & 1)
            out += b"LIST" + struct.pack("<I", len(movi)) + movi
        elif chunk_id == b"idx1":
            out += b"idx1" + struct.pack("<I", len(index)) + index
        else:
            out += data[position : position + 8 + size + (size & 1)]
        position += 8 + size + (size & 1)
    out[4:8] = struct.pack("<I", len(out) - 8)
    Path(path).write_bytes(bytes(out))
    return Path(path)
