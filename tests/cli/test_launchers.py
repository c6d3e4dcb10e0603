"""Sweeps run in parallel through Hydra's launcher plugins: joblib on this machine, submitit for
Slurm (composed only: no cluster here)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.plugins.launcher import Launcher
from hydra.utils import get_class
from tests.testing.configs import CONF_DIR

JOBLIB = "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"
SLURM = "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"

#: each job's log lines name the process that ran the job
PID_FORMAT = 'hydra.job_logging.formatters.simple.format="pid %(process)d %(message)s"'

#: one 5-frame toy scene at 32x64, random networks, no pre-training stage, no logger or figures
TINY = [
    "dataset=toy",
    "stream=single",
    "logger=none",
    "dataset.num_frames=5",
    "dataset.height=32",
    "dataset.width=64",
    "adaptation.update_cycles=1",
    "trainer.enable_progress_bar=false",
    "outputs.figures=false",
]


@pytest.mark.parametrize("config_name", ["train", "pretrain"])
@pytest.mark.parametrize(
    "overrides, target, settings",
    [
        (["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], JOBLIB, {"n_jobs": 2}),
        (
            [
                "hydra/launcher=submitit_slurm",
                "hydra.launcher.partition=gpu",
                "hydra.launcher.timeout_min=240",
                "hydra.launcher.gpus_per_node=1",
                "hydra.launcher.cpus_per_task=8",
                "trainer=gpu",
            ],
            SLURM,
            {"partition": "gpu", "timeout_min": 240, "gpus_per_node": 1, "cpus_per_task": 8},
        ),
    ],
    ids=["joblib", "submitit_slurm"],
)
def test_launcher_configs_compose_with_the_repo_conf(config_name, overrides, target, settings):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name, overrides=overrides, return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_ == target
    assert issubclass(get_class(target), Launcher)
    assert {key: launcher[key] for key in settings} == settings


def _job_pids(log: Path) -> set[int]:
    """Process ids in a job log written with PID_FORMAT."""
    return {
        int(line.split()[1]) for line in log.read_text().splitlines() if line.startswith("pid ")
    }


# a launcher is a surface of its own: its end-to-end run (three train.py processes, ~30 s) is
# in the slow tier; the configs above check that every launcher composes, in the default suite
@pytest.mark.slow
def test_a_joblib_multirun_runs_each_job_in_its_own_worker_with_its_results(repo_root, tmp_path):
    sweep_dir = tmp_path / "multirun"
    command = [
        sys.executable,
        "train.py",
        "-m",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "strategy=dual,expert",
        *TINY,
        f"hydra.sweep.dir={sweep_dir}",
        PID_FORMAT,
    ]
    env = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        command, cwd=repo_root, capture_output=True, text=True, timeout=300, env=env
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert "Joblib.Parallel(n_jobs=2" in result.stdout + result.stderr
    multirun = yaml.safe_load((sweep_dir / "multirun.yaml").read_text())
    assert multirun["hydra"]["launcher"]["_target_"] == JOBLIB

    pids = []
    for job, strategy in (("0", "dual"), ("1", "expert")):
        run_dir = sweep_dir / job
        overrides = yaml.safe_load((run_dir / ".hydra" / "overrides.yaml").read_text())
        assert f"strategy={strategy}" in overrides, overrides
        summary = json.loads((run_dir / "summary.json").read_text())["scenes"]
        assert [(row["scene"], row["frames_used"]) for row in summary] == [("00_toy_toy_00", 5)]
        trajectory = run_dir / "scenes" / "00_toy_toy_00" / "trajectory.txt"
        assert len(trajectory.read_text().splitlines()) == 5
        assert any((run_dir / "state").iterdir()), f"job {job} saved no state"
        pids.append(_job_pids(run_dir / "train.log"))
    assert len(pids[0]) == len(pids[1]) == 1 and pids[0] != pids[1], f"not two workers: {pids}"
