"""The protocol fanned out over a launcher's parallel jobs (`hydra/sweeper: protocol_units`):
one job per replicate x strategy into the sweep's folder, then the merge job."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import get_class
from tests.testing.configs import CONF_DIR, compose_config, hydra_job_config

from continual_slam.cli.fanout import merge_overrides, unit_overrides
from continual_slam.deploy.protocol import UnfinishedUnitError, protocol_strategies, run_protocol

SWEEPER = "hydra_plugins.continual_slam_fanout.protocol_units_sweeper.ProtocolUnitsSweeper"


def test_the_protocol_experiments_fan_out_through_the_protocol_units_sweeper():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", ["experiment=protocol_smoke"], return_hydra_config=True)
    assert cfg.hydra.sweeper._target_ == SWEEPER
    assert get_class(SWEEPER).__name__ == "ProtocolUnitsSweeper"


def test_one_unit_per_replicate_and_deployed_strategy_then_the_merge(tmp_path):
    cfg = compose_config("train", ["experiment=protocol_smoke"])
    strategies = protocol_strategies(cfg)
    assert strategies == [*cfg.protocol.strategies]  # the ablation's dual is among them
    units = unit_overrides(cfg, tmp_path)
    assert len(units) == cfg.protocol.replicates * len(strategies)
    assert units[1] == [
        f"protocol.fanout.folder={tmp_path}",
        "protocol.fanout.replicate=0",
        f"protocol.fanout.strategy={strategies[1]}",
    ]
    assert merge_overrides(tmp_path)[-1] == "protocol.fanout.merge=true"


def test_a_merge_before_its_units_refuses_naming_the_unit(tmp_path):
    overrides = [
        "experiment=protocol_smoke",
        "logger=none",
        "protocol.replicates=1",
        "protocol.strategies=[fixed]",
        "protocol.ablation.update_cycles=[]",
        "protocol.ablation.adaptive_thresholds=[]",
        f"pretraining.cache_dir={tmp_path / 'cache'}",
        "pretraining.steps=1",
        f"protocol.fanout.folder={tmp_path / 'run'}",
        "protocol.fanout.merge=true",
    ]
    strategy_cfgs = {"fixed": compose_config("train", ["strategy=fixed"]).strategy}
    with hydra_job_config("train", overrides, tmp_path / "run") as cfg:
        with pytest.raises(
            UnfinishedUnitError,
            match=r"replicate 0, strategy 'fixed' \(6 runs, e.g. .*fixed_c1/k1\)",
        ):
            run_protocol(cfg, tmp_path / "run", strategy_cfgs)


#: protocol_smoke with one replicate of expert and fixed and no Table 5: about a minute
SMALL = [
    "experiment=protocol_smoke",
    "logger=none",
    "protocol.replicates=1",
    "protocol.strategies=[expert,fixed]",
    "protocol.ablation.update_cycles=[]",
    "protocol.ablation.adaptive_thresholds=[]",
    "trainer.enable_progress_bar=false",
]
ENV = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1"}


def _train(repo_root: Path, *arguments: str) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [sys.executable, "train.py", *arguments],
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=900,
        env=ENV,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    return result


def _numbers(path: Path) -> dict:
    """protocol.json's numbers: the replicates' errors and scores, the summary (no paths, no
    timings)."""
    content = json.loads(path.read_text())
    untimed = {
        rep["replicate"]: {
            strategy: {
                stream: {
                    k: v for k, v in row.items() if k not in ("scene_dir", "seconds_per_frame")
                }
                for stream, row in rows.items()
            }
            for strategy, rows in rep["errors"].items()
        }
        for rep in content["replicates"]
    }
    return {
        "errors": untimed,
        "scores": [rep["scores"] for rep in content["replicates"]],
        "summary": content["summary"],
    }


# a launcher surface: ~3 min (a serial run, a fan-out, a resumed fan-out)
@pytest.mark.slow
def test_a_joblib_fan_out_equals_the_serial_protocol_and_reruns_only_a_failed_unit(
    repo_root, tmp_path
):
    cache = f"pretraining.cache_dir={tmp_path / 'cache'}"
    _train(repo_root, *SMALL, cache, f"hydra.run.dir={tmp_path / 'serial'}")
    fan = tmp_path / "fan"
    command = [
        "-m",
        *SMALL,
        cache,
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={fan}",
    ]
    _train(repo_root, *command)
    assert _numbers(fan / "protocol.json") == _numbers(tmp_path / "serial" / "protocol.json")
    assert sorted(p.name for p in fan.iterdir() if p.name.isdigit()) == ["0", "1", "2"]
    # the elapsed time counts the parallel jobs' overlap once: at most the work plus the merge
    times = json.loads((fan / "protocol.json").read_text())
    assert 0 < times["elapsed_seconds"] <= times["compute_seconds"] + times["wall_seconds"]
    # a unit that failed (its runs gone): the same command runs it again, and only it
    shutil.rmtree(fan / "replicate_0" / "runs" / "expert_c1")
    (fan / "protocol.json").unlink()
    finished = {p: p.stat().st_mtime_ns for p in (fan / "replicate_0").rglob("summary.json")}
    _train(repo_root, *command)
    assert _numbers(fan / "protocol.json") == _numbers(tmp_path / "serial" / "protocol.json")
    assert {p: p.stat().st_mtime_ns for p in finished} == finished  # fixed's: only read
