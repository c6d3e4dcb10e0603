"""Videos written from a toy scene, so that the ground truth is known."""

from __future__ import annotations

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
