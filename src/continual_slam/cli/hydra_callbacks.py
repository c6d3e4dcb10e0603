"""Hydra callbacks of train.py (conf/train.yaml, conf/pretrain.yaml: hydra.callbacks)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from continual_slam.cli.errors import report_error
from continual_slam.run_lock import RunFolderBusy, acquire_run_folder, release_run_folder


class RunFolderLock(Callback):
    """Takes the run folder's lock (continual_slam.run_lock) before Hydra writes into it
    (.hydra/, train.log), so a second `python train.py` on the same hydra.run.dir is refused
    before it touches the folder; given back when the run ends."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            acquire_run_folder(_run_dir(config))
        except RunFolderBusy as error:
            # Hydra turns a callback's exception into a warning and runs on: exit here instead
            raise SystemExit(report_error(error, status=1)) from None

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        release_run_folder(_run_dir(config))


def _run_dir(config: DictConfig) -> Path:
    return Path(str(OmegaConf.select(config, "hydra.run.dir"))).absolute()
