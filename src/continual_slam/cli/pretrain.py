"""The pre-training job: `python train.py --config-name pretrain`."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, random_split

from continual_slam.atomic_io import load_torch_file
from continual_slam.data.triplets import SceneTriplets
from continual_slam.data.types import collate_triplets
from continual_slam.deploy.build import build_loggers, build_networks, build_scenes, build_trainer
from continual_slam.lit.pretrain import PretrainModule
from continual_slam.networks.checkpoints import save_weights

log = logging.getLogger(__name__)


def run_pretraining(cfg: DictConfig, output_dir: Path) -> Path:
    """Pre-train on `cfg.dataset`; returns the path of the saved weights (`weights.pt`).

    With `resume: true` a run whose folder holds `checkpoints/last.ckpt` (the newest epoch's)
    continues from it, as the uninterrupted run would have (PretrainModule's checkpoints carry
    the random states); without a checkpoint it starts from the beginning. The checkpoint is
    read with `weights_only=True` (a file holding pickled code is refused by name).

    Under DDP (`trainer.strategy=ddp`) every rank runs this function: Lightning re-launches
    train.py for a node's further ranks in rank zero's Hydra folder (srun or torchrun start them
    instead on a cluster). Only global rank zero logs the hyperparameters and writes weights.pt;
    checkpoints and loggers guard themselves.
    """
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    depth_net, pose_net = build_networks(cfg.model)
    dataset = SceneTriplets(build_scenes(cfg.dataset, cfg.data.scenes))
    val_fraction = float(cfg.data.val_fraction)
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"data.val_fraction must be in [0, 1), got {val_fraction}")
    num_val = int(round(val_fraction * len(dataset)))
    train_set, val_set = random_split(
        dataset,
        [len(dataset) - num_val, num_val],
        generator=torch.Generator().manual_seed(cfg.seed),
    )
    loader_args = dict(
        batch_size=cfg.data.batch_size,
        num_workers=cfg.data.num_workers,
        collate_fn=collate_triplets,
    )
    train_loader = DataLoader(train_set, shuffle=True, drop_last=False, **loader_args)
    val_loader = DataLoader(val_set, shuffle=False, **loader_args) if num_val else None
    module = PretrainModule(
        depth_net,
        pose_net,
        loss=instantiate(cfg.loss),
        optimizer=instantiate(cfg.optimizer),
        lr_scheduler=instantiate(cfg.lr_scheduler) if cfg.get("lr_scheduler") else None,
        log_images_every_n_steps=cfg.log_images_every_n_steps,
        automask_warmup_steps=int(cfg.automask_warmup_steps),
        augmentation=instantiate(augmentation)
        if (augmentation := cfg.get("augmentation"))
        else None,
        augmentation_seed=int(cfg.seed),
    )
    loggers = build_loggers(cfg.get("logger"))
    # last.ckpt: a relative link to the newest epoch checkpoint, not a second copy of it
    checkpoint = ModelCheckpoint(dirpath=output_dir / "checkpoints", save_last="link")
    trainer = build_trainer(
        cfg.trainer, output_dir, logger=loggers or False, callbacks=[checkpoint]
    )
    if trainer.is_global_zero:  # known once the Trainer is built, also on other nodes
        for logger in loggers:
            logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    trainer.fit(
        module,
        train_dataloaders=train_loader,
        val_dataloaders=val_loader,
        ckpt_path=_resume_checkpoint(cfg, checkpoint.dirpath),
        weights_only=True,  # tensors and plain types only, whatever torch's default
    )
    weights_path = output_dir / "weights.pt"
    if trainer.is_global_zero:  # DDP keeps parameters equal (BatchNorm statistics: rank 0's)
        save_weights(
            weights_path,
            depth_net,
            pose_net,
            metadata={
                "stage": "pretrain",
                "dataset": OmegaConf.to_container(cfg.dataset, resolve=True),
                "scenes": OmegaConf.to_container(cfg.data.scenes, resolve=True),
                "epochs": trainer.current_epoch,
                "global_step": trainer.global_step,
            },
        )
        log.info("pre-trained weights written to %s", weights_path)
    trainer.strategy.barrier("pretrain weights saved")  # no rank returns before the file exists
    return weights_path


def _resume_checkpoint(cfg: DictConfig, checkpoint_dir: str | Path) -> Path | None:
    """`<checkpoint_dir>/last.ckpt` when `cfg.resume` is set and that file exists, else None."""
    if not cfg.get("resume", False):
        return None
    last = Path(checkpoint_dir) / "last.ckpt"
    if not last.exists():
        log.info("resume: no checkpoint %s yet, pre-training from the start", last)
        return None
    _check_weights_only(last)
    log.info("resuming pre-training from %s", last.resolve())
    return last


def _check_weights_only(path: Path) -> None:
    """Raise InputFileError naming `path` unless it reads with `weights_only=True` (no pickled
    code runs, whatever TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD says): Lightning's own refusal would not
    name the file."""
    load_torch_file(
        path.resolve(),
        "resume: the checkpoint (pickled code or a truncated file; delete it to pre-train from "
        "the start)",
    )
