"""outputs.video: overlay.mp4 per scene, one video frame per used frame."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from omegaconf import open_dict
from tests.testing.configs import compose_config

from continual_slam.deploy.adapt import run_adaptation
from continual_slam.evaluation.overlay import (
    FRAMES_DIR,
    add_overlay_frame,
    overlay_image,
    write_overlay_video,
)
from continual_slam.evaluation.protocol.render import OVERLAY_STILL, add_result


def _video_frames(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            return frames
        frames.append(image)


def test_train_py_writes_a_playable_overlay_of_every_used_frame(tmp_path: Path):
    cfg = compose_config(
        "train",
        [
            "dataset=toy",
            "stream=single",
            "logger=none",
            "adaptation.update_cycles=1",
            "trainer.enable_progress_bar=false",
            "outputs.video=true",
        ],
    )
    with open_dict(cfg):
        cfg.stream.scenes = [
            {**cfg.dataset, "num_frames": 6, "height": 32, "width": 64, "seed": s} for s in (0, 1)
        ]
    summary = json.loads(run_adaptation(cfg, tmp_path).read_text())["scenes"]
    for row in summary:
        folder = tmp_path / "scenes" / row["scene"]
        frames = _video_frames(folder / "overlay.mp4")
        assert len(frames) == row["frames_used"] == 6
        assert frames[0].shape == (32, 3 * 64, 3)
        assert not (folder / FRAMES_DIR).exists()  # joined into the video, then removed
        # the path panel draws something once the camera has moved; the depth panel too
        assert frames[-1][:, 128:].max() > 100 and frames[-1][:, 64:128].std() > 0
    # `cslam results add` keeps each scene's last overlay frame as the docs' still
    add_result(tmp_path, tmp_path / "results")
    for row in summary:
        still = cv2.imread(str(tmp_path / "results" / "scenes" / row["scene"] / OVERLAY_STILL))
        last = _video_frames(tmp_path / "scenes" / row["scene"] / "overlay.mp4")[-1]
        np.testing.assert_array_equal(still, last)


def test_frames_left_by_a_killed_run_are_joined_with_the_rest(tmp_path: Path):
    """What a run killed part-way wrote stays; the resumed scene's end writes all of it."""
    image = np.random.default_rng(0).random((16, 24, 3))
    path = np.array([[0.0, 0.0], [1.0, 2.0]])
    for frame_index in (0, 1, 2):  # before the kill
        add_overlay_frame(tmp_path, frame_index, overlay_image(image, None, path, None))
    for frame_index in (3, 4):  # after the resume
        depth = np.full((16, 24), 5.0)
        add_overlay_frame(tmp_path, frame_index, overlay_image(image, depth, path, path))
    assert write_overlay_video(tmp_path, fps=5.0) == 5
    frames = _video_frames(tmp_path / "overlay.mp4")
    assert len(frames) == 5 and frames[0].shape == (16, 72, 3)
    assert write_overlay_video(tmp_path) == 0  # nothing left to join
