"""A few pre-training steps on tiny images, through the real entry point and in-process."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import open_dict
from tests.testing.configs import compose_config, tiny_pretraining_config
from tests.testing.state import assert_same_state

from continual_slam.cli.pretrain import run_pretraining
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.networks.checkpoints import load_weights

TINY = ["experiment=smoke", "data.batch_size=2", "trainer.max_steps=3", "trainer.max_epochs=1"]


def test_train_py_pretrains_and_writes_weights_checkpoint_and_wandb_run(repo_root, tmp_path):
    run_dir = tmp_path / "run"
    env = {**os.environ, "WANDB_MODE": "offline", "HYDRA_FULL_ERROR": "1"}
    result = subprocess.run(
        [
            sys.executable,
            "train.py",
            "--config-name",
            "pretrain",
            *TINY,
            f"hydra.run.dir={run_dir}",
            "log_images_every_n_steps=1",
        ],
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (run_dir / "weights.pt").is_file()
    last = run_dir / "checkpoints" / "last.ckpt"
    assert last.is_symlink() and last.resolve() == last.parent / "epoch=0-step=3.ckpt"
    wandb_runs = list((run_dir / "wandb").glob("offline-run-*"))
    assert wandb_runs, "no offline W&B run was written"
    assert list(wandb_runs[0].glob("*.wandb")), "the W&B run holds no history file"
    depth_net, pose_net = DepthNet(), PoseNet()
    metadata = load_weights(run_dir / "weights.pt", depth_net, pose_net)
    assert metadata["stage"] == "pretrain" and metadata["global_step"] == 3


def test_pretraining_logs_losses_lr_and_images_to_csv_and_lowers_the_loss(tmp_path: Path):
    cfg = compose_config(
        "pretrain",
        [
            "experiment=smoke",
            "logger=csv",
            "data.batch_size=6",
            "trainer.max_epochs=3",
            "log_images_every_n_steps=5",
            "optimizer.lr=1e-3",
            "dataset.num_frames=8",
            f"logger.csv.save_dir={tmp_path}",
        ],
    )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
    weights = run_pretraining(cfg, tmp_path)
    assert weights == tmp_path / "weights.pt" and weights.is_file()
    metrics_files = list(tmp_path.glob("csv/version_*/metrics.csv"))
    assert metrics_files
    rows = list(csv.DictReader(metrics_files[0].open()))
    losses = [float(r["pretrain/loss"]) for r in rows if r.get("pretrain/loss")]
    lrs = [float(r["pretrain/lr"]) for r in rows if r.get("pretrain/lr")]
    assert len(losses) == 6 and lrs and lrs[0] == pytest.approx(1e-3)  # 2 steps per epoch
    assert sum(losses[-3:]) / 3 < losses[0], f"loss did not go down: {losses}"
    assert list(tmp_path.glob("csv/version_*/images/pretrain_depth_step*.png"))
    assert torch.load(weights, map_location="cpu", weights_only=True)["format"] == (
        "continual_slam.weights"
    )


def test_the_first_steps_train_without_the_automask(tmp_path: Path):
    cfg = compose_config(
        "pretrain",
        [
            "experiment=smoke",
            "logger=csv",
            "data.batch_size=6",
            "trainer.max_epochs=2",
            "log_images_every_n_steps=0",
            "automask_warmup_steps=2",
            "dataset.num_frames=8",
            f"logger.csv.save_dir={tmp_path}",
        ],
    )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
    run_pretraining(cfg, tmp_path)
    rows = list(csv.DictReader(next(tmp_path.glob("csv/version_*/metrics.csv")).open()))
    fractions = [
        float(r["pretrain/automask_fraction"]) for r in rows if r.get("pretrain/automask_fraction")
    ]
    assert len(fractions) == 4
    # the fraction of pixels the loss keeps: all of them without the auto-mask
    assert fractions[:2] == [1.0, 1.0] and max(fractions[2:]) < 1.0, fractions


def test_a_pretraining_resumed_from_its_last_checkpoint_ends_as_the_uninterrupted_one(
    tmp_path: Path,
):
    uninterrupted = run_pretraining(tiny_pretraining_config(2, False), tmp_path / "whole")
    stopped = tmp_path / "stopped"
    run_pretraining(tiny_pretraining_config(1, False), stopped)  # as if killed after epoch 1
    resumed = run_pretraining(tiny_pretraining_config(2, True), stopped)
    expected, got = (torch.load(w, weights_only=True) for w in (uninterrupted, resumed))
    for net in ("depth_net", "pose_net"):
        assert_same_state(expected[net], got[net], net)
    # the resumed fit ran epoch 2 only: its checkpoint is the second epoch's
    assert [p.name for p in (stopped / "checkpoints").glob("epoch=*")] == ["epoch=1-step=4.ckpt"]
