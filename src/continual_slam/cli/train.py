"""The Hydra job behind `python train.py`: dispatches on `cfg.task`."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from continual_slam.deploy.console import quiet_console

TASKS = ("pretrain", "adapt")


def run(cfg: DictConfig) -> Path:
    """Run the task the config names; returns the main artefact's path."""
    quiet_console()
    output_dir = Path(HydraConfig.get().runtime.output_dir)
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
    raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
