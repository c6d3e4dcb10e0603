"""Turning composed configs into objects: networks with their initial weights, loggers, trainer."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from continual_slam.deploy.console import SceneProgressBar
from continual_slam.errors import ConfigError
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.networks.checkpoints import (
    load_clslam_weights,
    load_monodepth2_weights,
    load_weights,
)

log = logging.getLogger(__name__)

WEIGHT_FORMATS = ("native", "clslam", "monodepth2")


def build_networks(model_cfg: DictConfig) -> tuple[DepthNet, PoseNet]:
    """DepthNet and PoseNet from `conf/model`, with `model.weights` loaded when a path is given.

    weights.format: `native` (this project's weights.pt), `clslam` (the authors' released folder)
    or `monodepth2` (a Monodepth2 models folder).
    """
    depth_net = instantiate(model_cfg.depth_net)
    pose_net = instantiate(model_cfg.pose_net)
    weights = model_cfg.get("weights")
    if weights is not None and weights.get("path"):
        fmt, path = weights.get("format", "native"), Path(str(weights.path)).expanduser()
        if fmt == "native":
            load_weights(path, depth_net, pose_net)
        elif fmt == "clslam":
            load_clslam_weights(path, depth_net, pose_net)
        elif fmt == "monodepth2":
            load_monodepth2_weights(path, depth_net, pose_net)
        else:
            raise ConfigError(
                f"unknown model.weights.format {fmt!r}; valid: {', '.join(WEIGHT_FORMATS)}"
            )
        log.info("loaded %s weights from %s", fmt, path)
    return depth_net, pose_net


def build_scenes(dataset_cfg: DictConfig, scene_overrides: ListConfig | None) -> list:
    """One scene per entry of `scene_overrides` (each merged into `dataset_cfg`), or just one."""
    if not scene_overrides:
        return [instantiate(dataset_cfg)]
    return [instantiate(OmegaConf.merge(dataset_cfg, override)) for override in scene_overrides]


def build_loggers(logger_cfg: DictConfig | None) -> list[Logger]:
    """Loggers from `conf/logger`: a dict keyed by name, each entry with a `_target_`."""
    if not logger_cfg:
        return []
    return [instantiate(entry) for entry in logger_cfg.values() if entry is not None]


#: `trainer.accelerator` -> the torch device a live session (which runs no Trainer) uses
_ACCELERATOR_DEVICES = {"cpu": "cpu", "gpu": "cuda", "cuda": "cuda", "mps": "mps"}


def trainer_device(trainer_cfg: DictConfig) -> str:
    """The torch device of `conf/trainer`'s accelerator ("auto": cuda where available, else
    cpu), for what runs its networks without a Trainer."""
    accelerator = str(trainer_cfg.get("accelerator", "cpu"))
    if accelerator == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if accelerator not in _ACCELERATOR_DEVICES:
        raise ConfigError(
            f"trainer.accelerator={accelerator!r}: a live session runs on one of "
            f"{', '.join(sorted(_ACCELERATOR_DEVICES))} or auto"
        )
    return _ACCELERATOR_DEVICES[accelerator]


def build_trainer(
    trainer_cfg: DictConfig,
    output_dir: Path,
    callbacks: list | None = None,
    progress_label: str | None = None,
    **kwargs,
) -> L.Trainer:
    """Trainer from `conf/trainer` writing under `output_dir`; `kwargs` override the config.

    progress_label: what the progress bar says is running (e.g. the scene), when it is enabled.

    `trainer.callbacks` (a dict keyed by name, each entry with a `_target_`) adds Lightning
    callbacks after the caller's `callbacks`. Strategy, devices and num_nodes pass through as
    configured (`trainer.strategy=ddp trainer.devices=N trainer.num_nodes=M`).
    """
    trainer_cfg = trainer_cfg.copy()  # shallow: keeps the parent, so interpolations resolve
    with open_dict(trainer_cfg):
        configured = trainer_cfg.pop("callbacks", None) or {}
    extra = []
    for name, entry in configured.items():
        if entry is None:
            continue
        if not isinstance(entry, DictConfig) or "_target_" not in entry:
            raise ValueError(f"trainer.callbacks.{name}: expected a mapping with a _target_")
        extra.append(instantiate(entry))
    if progress_label is not None and trainer_cfg.get("enable_progress_bar", True):
        extra.append(SceneProgressBar(progress_label))
    return instantiate(
        trainer_cfg,
        default_root_dir=str(output_dir),
        callbacks=[*(callbacks or []), *extra],
        **kwargs,
    )
