"""`python train.py stream=single dataset=NAME ...` on a tiny scene in each dataset's official
layout writes the outputs of the main command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from omegaconf import open_dict
from tests.testing.cityscapes import NATIVE_HEIGHT, NATIVE_WIDTH, write_snippet
from tests.testing.configs import compose_config
from tests.testing.folder_scene import HEIGHT, WIDTH, write_folder
from tests.testing.robotcar import TRAVERSAL, write_traversal

from continual_slam.deploy.adapt import run_adaptation

FRAMES = 7
COMMON = [
    "stream=single",
    "dataset.height=32",
    "dataset.width=64",
    "logger=none",
    "adaptation.update_cycles=1",
    "adaptation.min_distance_m=0",
]


def noise_image(frame: int, height: int, width: int, channels: int) -> np.ndarray:
    """(H, W, C) uint8 uniform noise, its own per frame: texture for the networks."""
    return np.random.default_rng(frame).integers(0, 256, (height, width, channels), np.uint8)


def run_scene(overrides: list[str], output_dir: Path) -> list[dict]:
    """Run the deployment job on one scene; the summary.json rows."""
    cfg = compose_config("train", COMMON + overrides)
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
    return json.loads(run_adaptation(cfg, output_dir).read_text())["scenes"]


def scene_metrics(output_dir: Path, summary: list[dict], folder_name: str) -> dict:
    """metrics.json of the run's only scene, after checking its files hold one row per frame."""
    assert [row["scene"] for row in summary] == [folder_name]
    folder = output_dir / "scenes" / folder_name
    trajectory = (folder / "trajectory.txt").read_text().splitlines()
    indices = [int(i) for i in (folder / "frame_indices.txt").read_text().split()]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert len(trajectory) == len(indices) == metrics["frames_used"] == FRAMES
    assert indices == list(range(FRAMES))
    rows = np.array([[float(v) for v in line.split()] for line in trajectory])
    assert rows.shape == (FRAMES, 12) and np.isfinite(rows).all()
    assert (folder / "trajectory.png").stat().st_size > 0
    assert summary[0]["frames_used"] == FRAMES
    return metrics


def test_robotcar_traversal_runs_end_to_end(tmp_path: Path):
    traversal = write_traversal(
        tmp_path / "robotcar",
        count=FRAMES,
        rgb_at=lambda i: noise_image(i, 32, 64, 3),
    )
    overrides = [
        "dataset=robotcar",
        f"dataset.root={tmp_path / 'robotcar'}",
        "dataset.first_frame=0",
        f"dataset.last_frame={FRAMES - 1}",
        "dataset.stride=1",
        f"dataset.rtk_path={traversal / 'rtk.csv'}",
    ]
    output_dir = tmp_path / "run"
    summary = run_scene(overrides, output_dir)
    name = f"00_robotcar_robotcar_{TRAVERSAL}_0-{FRAMES - 1}"
    metrics = scene_metrics(output_dir, summary, name)
    assert metrics["speed_source"] == "ins"
    assert metrics["ate_m"] is not None and metrics["ate_m"] >= 0


def test_cityscapes_snippet_runs_end_to_end(tmp_path: Path):
    root = tmp_path / "cityscapes"
    write_snippet(
        root,
        frame_numbers=range(FRAMES),
        image_bgr=lambda i: noise_image(i, NATIVE_HEIGHT, NATIVE_WIDTH, 3),
    )
    output_dir = tmp_path / "run"
    summary = run_scene(["dataset=cityscapes", f"dataset.root={root}"], output_dir)
    metrics = scene_metrics(output_dir, summary, "00_cityscapes_cityscapes_aachen_000000_000000")
    assert metrics["speed_source"] == "vehicle"
    assert metrics["ate_m"] is None  # Cityscapes has no ground-truth poses


def test_folder_scene_runs_end_to_end(tmp_path: Path):
    root = tmp_path / "drive"
    write_folder(
        root,
        count=FRAMES,
        speed="timestamp_s,speed_mps\n0.0,2.0\n1.0,2.0\n",
        poses="".join(f"1 0 0 0 0 1 0 0 0 0 1 {0.2 * i:.1f}\n" for i in range(FRAMES)),
        image_at=lambda i: noise_image(i, HEIGHT, WIDTH, 3),
    )
    overrides = ["dataset=folder", f"dataset.root={root}", "dataset.poses=poses.txt"]
    output_dir = tmp_path / "run"
    summary = run_scene(overrides, output_dir)
    metrics = scene_metrics(output_dir, summary, "00_own_camera_drive")
    assert metrics["speed_source"] == "file (speed.csv, interpolated)"
    assert metrics["ate_m"] is not None and metrics["ate_m"] >= 0
