"""`python train.py` itself: the smoke experiment (pre-training stage, two scenes of the paper's
stream and a loop scene through the gtsam backend) as a Hydra multirun."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

STREAM = [
    "00_kitti_like_kitti_like_00",
    "01_robotcar_like_robotcar_like_00",
    "02_smoke_loop_smoke_loop_00",
]


# About 140 s on the 2-core machine: slow, to keep the default suite under 15 minutes; the
# one-scene runs of tests/cli/test_adapt_run.py cover the deployment job in the default suite.
@pytest.mark.slow
def test_smoke_multirun_pretrains_once_and_deploys_every_strategy_over_the_stream(
    repo_root, tmp_path
):
    sweep_dir = tmp_path / "multirun"
    command = [
        sys.executable,
        "train.py",
        "-m",
        "experiment=smoke_slam",  # the smoke through slam=gtsam with its loop settings
        "strategy=dual,fixed",
        "logger=csv",
        f"stream.cache_dir={tmp_path / 'scenes'}",
        f"pretraining.cache_dir={tmp_path / 'pretrained'}",
        f"hydra.sweep.dir={sweep_dir}",
        "trainer.enable_progress_bar=false",
    ]
    env = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        command, cwd=repo_root, capture_output=True, text=True, timeout=600, env=env
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert len(list((tmp_path / "pretrained").glob("*.pt"))) == 1, "pre-trained once, then cached"
    for job in ("0", "1"):
        run_dir = sweep_dir / job
        assert (run_dir / "pretrain" / "weights.pt").is_file()
        summary = json.loads((run_dir / "summary.json").read_text())["scenes"]
        assert [row["scene"] for row in summary] == STREAM
        for row in summary:
            folder = run_dir / "scenes" / row["scene"]
            assert row["frames_used"] >= 3 and row["ate_m"] >= 0
            for name in ("trajectory.txt", "trajectory_odometry.txt", "loops.json", "map.ply"):
                assert (folder / name).is_file(), f"{folder.name}/{name}"
        loop_scene = summary[-1]
        assert loop_scene["loops_accepted"] >= 1, "the loop scene closes no loop"
        loops = json.loads((run_dir / "scenes" / STREAM[-1] / "loops.json").read_text())
        accepted = [loop for loop in loops["loops"] if loop["reason"] == "accepted"]
        for loop in accepted:  # the second lap (from frame 68) revisits the first frames
            assert loop["frame_later"] >= 68 and loop["frame_earlier"] <= 12, loop
        assert loop_scene["ate_m"] != loop_scene["ate_m_odometry"], "optimisation moved nothing"
    dual_log = (sweep_dir / "0" / "train.log").read_text()
    assert (
        "pre-training" in dual_log
        and "from the cache" in (sweep_dir / "1" / "train.log").read_text()
    )
    assert "replay buffer seeded" in dual_log
