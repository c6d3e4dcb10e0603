"""`python train.py` itself: the smoke experiment over the default stream, as a Hydra multirun."""

from __future__ import annotations

import json
import os
import subprocess
import sys

STREAM = ["kitti_like_00", "robotcar_like_00", "kitti_like_01", "robotcar_like_01"]


def test_smoke_multirun_pretrains_once_and_deploys_every_strategy_over_the_stream(
    repo_root, tmp_path
):
    sweep_dir = tmp_path / "multirun"
    command = [
        sys.executable,
        "train.py",
        "-m",
        "experiment=smoke",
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
        assert [row["scene"] for row in summary] == [
            f"{i:02d}_{name.rsplit('_', 1)[0]}_{name}" for i, name in enumerate(STREAM)
        ]
        for row in summary:
            assert row["frames_used"] >= 3 and row["ate_m"] >= 0
            assert (run_dir / "scenes" / row["scene"] / "trajectory.txt").is_file()
    dual_log = (sweep_dir / "0" / "train.log").read_text()
    assert (
        "pre-training" in dual_log
        and "from the cache" in (sweep_dir / "1" / "train.log").read_text()
    )
    assert "replay buffer seeded" in dual_log
