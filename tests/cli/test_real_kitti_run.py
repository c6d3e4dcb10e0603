"""The deployment job on real KITTI: the shared sequence 06 snippet, a few frames, tiny images."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from omegaconf import open_dict
from tests.testing.configs import compose_config

from continual_slam.deploy.adapt import run_adaptation

FIRST_FRAME, LAST_FRAME, STRIDE = 10, 20, 2  # frames 10, 12, ..., 20 of the snippet


def test_real_kitti_snippet_runs_end_to_end(shared_data, tmp_path: Path):
    root = shared_data / "kitti_odometry"
    if not root.is_dir():
        pytest.skip(f"KITTI odometry snippet not found at {root}")
    cfg = compose_config(
        "train",
        [
            "stream=single",
            "dataset=kitti",
            f"dataset.root={root}",
            "dataset.sequence=06",
            "dataset.speed_source=poses",
            "dataset.height=32",
            "dataset.width=96",
            f"dataset.first_frame={FIRST_FRAME}",
            f"dataset.last_frame={LAST_FRAME}",
            f"dataset.stride={STRIDE}",
            "logger=none",
            "adaptation.update_cycles=1",
        ],
    )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
    summary = json.loads(run_adaptation(cfg, tmp_path).read_text())["scenes"]
    assert [row["scene"] for row in summary] == ["00_kitti_kitti_06"]
    folder = tmp_path / "scenes" / "00_kitti_kitti_06"
    trajectory = (folder / "trajectory.txt").read_text().splitlines()
    indices = [int(i) for i in (folder / "frame_indices.txt").read_text().split()]
    metrics = json.loads((folder / "metrics.json").read_text())
    frames = len(range(FIRST_FRAME, LAST_FRAME + 1, STRIDE))
    assert metrics["frames_total"] == frames
    assert len(trajectory) == len(indices) == metrics["frames_used"] == frames  # 2.3 m apart
    assert indices == list(range(frames))  # positions within the selected frames
    assert all(np.isfinite([float(v) for v in line.split()]).all() for line in trajectory)
    assert metrics["speed_source"] == "poses (derived from ground truth; not a sensor)"
    assert metrics["ate_m"] is not None and metrics["ate_m"] >= 0
