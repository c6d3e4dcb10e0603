"""dataset=video: a video the test writes from a toy scene, against the same frames as PNGs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import open_dict
from tests.testing.configs import compose_config
from tests.testing.video import FPS, FRAMES, HEIGHT, WIDTH, write_mjpeg_avi, write_toy_video

from continual_slam.data.files import CorruptImageError, DatasetFormatError
from continual_slam.data.toy import ToyScene
from continual_slam.data.video import VideoScene
from continual_slam.deploy.adapt import run_adaptation
from continual_slam.deploy.live import video_frames


def _as_png_folder(video: VideoScene, folder: Path) -> Path:
    """The video's decoded frames as the folder layout, with the video's timestamps."""
    (folder / "images").mkdir(parents=True)
    capture = cv2.VideoCapture(str(video.path))
    for index in range(len(video)):
        ok, bgr = capture.read()
        assert ok
        cv2.imwrite(str(folder / "images" / f"{index:06d}.png"), bgr)
    for name in ("intrinsics.yaml", "speed.csv", "poses.txt"):
        (folder / name).write_bytes((video.path.parent / name).read_bytes())
    (folder / "times.txt").write_text("".join(f"{float(t)!r}\n" for t in video.times_s))
    return folder


def test_frames_times_and_ground_truth_come_from_the_video(tmp_path):
    video = VideoScene(write_toy_video(tmp_path), poses="poses.txt", environment="mine")
    assert len(video) == FRAMES and video.native_size == (HEIGHT, WIDTH)
    np.testing.assert_allclose(video.times_s, np.arange(FRAMES) / FPS, atol=1e-9)
    toy = ToyScene(num_frames=FRAMES, height=HEIGHT, width=WIDTH, seed=0)
    for index in (0, 5, 2):  # an earlier frame after a later one reopens the file
        frame = video[index]
        assert frame.index == index and frame.timestamp_s == video.times_s[index]
        # FFV1 is lossless: the 8-bit frames as written
        np.testing.assert_allclose(frame.image.numpy(), toy[index].image.numpy(), atol=0.5 / 255)
    np.testing.assert_allclose(video.speeds_mps, toy.speeds_mps, atol=1e-9)
    np.testing.assert_allclose(video.ground_truth_T_world_cam, toy.ground_truth_T_world_cam)


def test_a_frame_range_with_stride_and_a_lossy_codec(tmp_path):
    path = write_toy_video(tmp_path, fourcc="mp4v", name="drive.mp4")
    video = VideoScene(path, first_frame=1, last_frame=7, stride=3, height=16, width=32)
    assert list(video.frame_numbers) == [1, 4, 7] and video[2].image.shape == (3, 16, 32)
    toy = ToyScene(num_frames=FRAMES, height=HEIGHT, width=WIDTH, seed=0)
    full = VideoScene(path)
    error = np.abs(full[4].image.numpy() - toy[4].image.numpy()).mean()
    assert error < 0.05, f"mp4v changed the frame by {error:.3f} on average"


def test_bad_videos_get_clear_errors(tmp_path):
    path = write_toy_video(tmp_path)
    with pytest.raises(ValueError, match="cslam live --camera"):
        VideoScene(0)
    with pytest.raises(DatasetFormatError, match="not found"):
        VideoScene(tmp_path / "missing.mkv")
    (tmp_path / "noise.mkv").write_bytes(b"not a video at all" * 100)
    with pytest.raises(DatasetFormatError, match="noise.mkv"):
        VideoScene(tmp_path / "noise.mkv")
    with pytest.raises(DatasetFormatError, match="intrinsics"):
        VideoScene(path, intrinsics="nowhere.yaml")
    video = VideoScene(path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 3])  # truncated after the scan
    with pytest.raises(CorruptImageError, match="does not decode"):
        [video[index] for index in range(len(video))]


def test_a_truncated_video_uses_the_frames_that_decode(tmp_path):
    path = write_toy_video(tmp_path, fourcc="MJPG", name="drive.avi")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    video = VideoScene(path)
    assert 0 < len(video) < FRAMES
    assert len(video) + video.frames_undecodable == FRAMES


def _size_changing_video(tmp_path: Path) -> Path:
    """Frames 0-2 at 64x32, 3-5 at 96x48 (OpenCV's FFmpeg backend scales those to 64x32)."""
    frames = [np.full((32, 64, 3), 40 * i, np.uint8) for i in range(3)]
    frames += [np.full((48, 96, 3), 40 * i, np.uint8) for i in range(3, 6)]
    path = write_mjpeg_avi(tmp_path / "switched.avi", frames)
    (tmp_path / "intrinsics.yaml").write_text("fx: 50\nfy: 50\ncx: 32\ncy: 16\n")
    return path


def test_frames_that_change_size_are_corrupt_images_in_the_dataset_and_the_live_feed(tmp_path):
    path = _size_changing_video(tmp_path)
    video = VideoScene(path, speed=None, speed_mps=1.0)
    assert video.native_size == (32, 64) and len(video) == 6
    [video[index] for index in range(3)]
    for index in range(3, 6):
        with pytest.raises(CorruptImageError, match=f"frame {index} is 96x48, the video's frames"):
            video[index]
    # the live feed hands them over at their own size: the session skips and counts them
    sizes = [image.shape[:2] for image, _ in video_frames(path)]
    assert sizes == [(32, 64)] * 3 + [(48, 96)] * 3


def test_a_truncated_container_is_warned_about_in_the_dataset_and_the_live_feed(tmp_path, caplog):
    path = write_mjpeg_avi(
        tmp_path / "cut.avi", [np.full((32, 64, 3), i, np.uint8) for i in range(10)]
    )
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with caplog.at_level("WARNING"):
        decoded = len(list(video_frames(path)))
    assert 0 < decoded < 10
    assert f"cut.avi: the container announces 10 frames, {decoded} decode" in caplog.text
    caplog.clear()
    (tmp_path / "intrinsics.yaml").write_text("fx: 50\nfy: 50\ncx: 32\ncy: 16\n")
    with caplog.at_level("WARNING"):
        video = VideoScene(path, speed=None, speed_mps=1.0)
    assert len(video) == decoded
    assert f"cut.avi: the container announces 10 frames, {decoded} decode" in caplog.text


def test_train_py_on_a_lossless_video_equals_the_folder_loader_on_its_frames(tmp_path):
    """The video's frames as PNGs through dataset=folder give the same trajectory, bit for
    bit, and so the same ATE; with a lossy codec only the compression differs."""
    video_path = write_toy_video(tmp_path / "video")
    folder = _as_png_folder(VideoScene(video_path), tmp_path / "folder")
    base = ["stream=single", "logger=none", "adaptation.update_cycles=2"]
    base += ["trainer.enable_progress_bar=false", "dataset.height=32", "dataset.width=64"]
    base += ["outputs.figures=false"]
    runs = {
        "video": ["dataset=video", f"dataset.path={video_path}", "dataset.poses=poses.txt"],
        "folder": ["dataset=folder", f"dataset.root={folder}", "dataset.poses=poses.txt"],
    }
    results = {}
    for name, overrides in runs.items():
        cfg = compose_config("train", base + overrides + ["dataset.scene_name=drive"])
        with open_dict(cfg):
            cfg.dataset.environment = "mine"
        summary = run_adaptation(cfg, tmp_path / f"run_{name}")
        results[name] = json.loads(summary.read_text())["scenes"][0]
        assert results[name]["ate_m"] is not None
    folders = {name: tmp_path / f"run_{name}" / "scenes" / "00_mine_drive" for name in runs}
    trajectories = {name: (f / "trajectory.txt").read_bytes() for name, f in folders.items()}
    assert trajectories["video"] == trajectories["folder"]
    assert results["video"]["ate_m"] == results["folder"]["ate_m"]
