"""WANDB_MODE decides whether the W&B logger uploads; offline when it is unset."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from tests.testing.configs import hydra_job_config

from continual_slam.deploy.wandb_logger import wandb_offline


@pytest.mark.parametrize(
    ("mode", "offline"),
    [(None, True), ("offline", True), ("dryrun", True), ("online", False), ("disabled", False)],
)
def test_wandb_mode_decides_unless_the_config_does(mode, offline):
    environment = {} if mode is None else {"WANDB_MODE": mode}
    assert wandb_offline(None, environment) is offline
    assert wandb_offline(True, environment) is True
    assert wandb_offline(False, environment) is False


@pytest.mark.parametrize(("mode", "offline"), [("online", False), ("offline", True)])
def test_the_configured_logger_gets_the_mode_of_the_environment(
    monkeypatch, tmp_path, mode, offline
):
    monkeypatch.setenv("WANDB_MODE", mode)
    with hydra_job_config("train", ["logger=wandb"], tmp_path) as cfg:
        logger = instantiate(cfg.logger.wandb)
    assert logger._offline is offline  # what Lightning turns into WANDB_MODE=dryrun or not
