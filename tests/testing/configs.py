"""Composing the project's Hydra configs inside tests."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig

from continual_slam.deploy.job_config import job_config

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def compose_config(config_name: str = "train", overrides: list[str] | None = None) -> DictConfig:
    """The composed config (without the hydra node), as train.py would see it."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name=config_name, overrides=overrides or [])


@contextmanager
def hydra_job_config(
    config_name: str, overrides: list[str], output_dir: Path
) -> Iterator[DictConfig]:
    """The composed config as a job of train.py sees it, with Hydra's own node set (so that
    `${hydra:runtime.output_dir}` resolves, to `output_dir`) while the block runs."""
    with job_config(overrides, output_dir, CONF_DIR, config_name) as (cfg, _choices):
        yield cfg


def config_options(group: str) -> list[str]:
    """Option names of one config group on Hydra's search path: conf/<group>/*.yaml plus what
    installed plugins add through a SearchPathPlugin."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))


def tiny_pretraining_config(epochs: int, resume: bool) -> DictConfig:
    """`--config-name pretrain` on the smoke scenes: two steps of two shuffled, augmented
    triplets per epoch, no logger, no progress bar."""
    from omegaconf import open_dict

    cfg = compose_config(
        "pretrain",
        [
            "experiment=smoke",
            "logger=none",
            "data.batch_size=2",
            "dataset.num_frames=4",
            f"trainer.max_epochs={epochs}",
            "log_images_every_n_steps=0",
            f"resume={str(resume).lower()}",
        ],
    )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
    return cfg
