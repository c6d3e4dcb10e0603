"""`cslam live` on a video the test writes: the batch job's result on the same video."""

from __future__ import annotations

import json
import logging

import cv2
import pytest
from tests.testing.configs import compose_config
from tests.testing.video import write_toy_video

from continual_slam.cli.main import main
from continual_slam.deploy.adapt import run_adaptation

OVERRIDES = ["stream=single", "logger=none", "adaptation.update_cycles=2"]


def test_cslam_live_on_a_video_equals_train_py_on_it(tmp_path, capsys, caplog):
    caplog.set_level(logging.INFO, logger="continual_slam.viewer.live")
    video = write_toy_video(tmp_path / "video")
    status = main(
        [
            "live",
            "--video", str(video),
            "--intrinsics", str(video.parent / "intrinsics.yaml"),
            "--speed-csv", str(video.parent / "speed.csv"),
            "--poses", str(video.parent / "poses.txt"),
            "--height", "32", "--width", "64",
            "--environment", "mine", "--name", "drive",
            "--out", str(tmp_path / "live"),
            "--viewer",
            *OVERRIDES, "outputs.video=true", "viewer.port=0",
        ]
    )  # fmt: skip
    assert status == 0
    assert "live viewer on http://127.0.0.1:" in caplog.text  # and it changed no result below
    printed = capsys.readouterr().out
    assert "8 frames" in printed and "used" in printed and "ATE" in printed

    cfg = compose_config(
        "train",
        [
            *OVERRIDES,
            "trainer.enable_progress_bar=false",
            "dataset=video",
            f"dataset.path={video}",
            "dataset.poses=poses.txt",
            "dataset.height=32",
            "dataset.width=64",
            "dataset.environment=mine",
            "dataset.scene_name=drive",
        ],
    )
    run_adaptation(cfg, tmp_path / "batch")
    scene = "scenes/00_mine_drive"
    pictures = sorted(p.name for p in (tmp_path / "batch" / scene / "frames").iterdir())
    assert len(pictures) > 8  # every used frame's image, and the depth maps
    for name in ("trajectory.txt", "frame_indices.txt", "ground_truth.txt", *pictures):
        name = name if name.endswith(".txt") else f"frames/{name}"
        live = (tmp_path / "live" / scene / name).read_bytes()
        assert live == (tmp_path / "batch" / scene / name).read_bytes(), name
    live_metrics = json.loads((tmp_path / "live" / scene / "metrics.json").read_text())
    batch_metrics = json.loads((tmp_path / "batch" / scene / "metrics.json").read_text())
    for key in ("ate_m", "rpe_trans_m", "path_length_ratio", "frames_used", "speed_source"):
        assert live_metrics[key] == batch_metrics[key], key
    assert live_metrics["speed_source"] == "file (speed.csv, interpolated)"
    overlay = cv2.VideoCapture(str(tmp_path / "live" / scene / "overlay.mp4"))
    assert int(overlay.get(cv2.CAP_PROP_FRAME_COUNT)) == live_metrics["frames_used"]


def test_cslam_live_reports_a_source_it_cannot_open(tmp_path, capsys):
    (tmp_path / "K.yaml").write_text("fx: 50\nfy: 50\ncx: 32\ncy: 16\n")
    (tmp_path / "broken.mp4").write_bytes(b"no video here")
    argv = ["live", "--video", str(tmp_path / "broken.mp4"), "--intrinsics"]
    assert main([*argv, str(tmp_path / "K.yaml"), "--out", str(tmp_path / "run"), *OVERRIDES]) == 2
    assert "cannot open the video" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a source is required
        main(["live", "--intrinsics", str(tmp_path / "K.yaml")])
