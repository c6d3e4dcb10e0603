"""The Hydra job behind `python train.py`: dispatches on `cfg.task`."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from continual_slam.cli.errors import user_errors_reported
from continual_slam.deploy.preflight import check_before_work
from continual_slam.errors import ConfigError

TASKS = ("pretrain", "adapt")


def run(cfg: DictConfig) -> Path:
    """Run the task the config names; returns the main artefact's path. A user's mistake
    (`continual_slam.errors.UserError`) ends it with one line (`continual_slam.cli.errors`),
    the config checked first (`continual_slam.deploy.preflight`)."""
    with user_errors_reported():
        hydra_config = HydraConfig.get()
        check_before_work(
            cfg, overrides=list(hydra_config.overrides.task), choices=hydra_config.runtime.choices
        )
        from continual_slam.deploy.console import quiet_console  # imports Lightning

        quiet_console()
        return _run_task(cfg, Path(hydra_config.runtime.output_dir))


def _run_task(cfg: DictConfig, output_dir: Path) -> Path:
    task = cfg.get("task")
    if task == "pretrain":
        from continual_slam.cli.pretrain import run_pretraining

        return run_pretraining(cfg, output_dir)
    if task == "adapt" and cfg.get("protocol") is not None:  # experiment=protocol*
        from continual_slam.cli.protocol import run_protocol_job

        return run_protocol_job(cfg, output_dir)
    if task == "adapt":
        from continual_slam.deploy.adapt import run_adaptation

        command = " ".join(["python train.py", *HydraConfig.get().overrides.task])
        return run_adaptation(cfg, output_dir, command=command)
    raise ConfigError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
