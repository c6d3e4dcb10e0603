"""Offline self-supervised pre-training of DepthNet and PoseNet (paper, implementation details)."""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Iterable

import lightning as L
import torch
from torch import nn

from continual_slam.data.augmentation import TripletAugmentation
from continual_slam.data.types import Triplet
from continual_slam.learning import forward_triplet
from continual_slam.lit.image_logging import log_image_pairs
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet

log = logging.getLogger(__name__)

OptimizerFactory = Callable[[Iterable[nn.Parameter]], torch.optim.Optimizer]
SchedulerFactory = Callable[[torch.optim.Optimizer], torch.optim.lr_scheduler.LRScheduler]


class PretrainModule(L.LightningModule):
    """Trains both networks end to end on triplets (t-2, t-1, t) with the self-supervised loss.

    optimizer / lr_scheduler are factories (Hydra `_partial_: true`); the paper uses
    Adam(1e-4, betas 0.9/0.999) with a step decay to 1e-5 after 15 epochs (scheduler stepped per
    epoch; lr_scheduler_interval="step" steps it per batch, for short schedules counted in steps).

    automask_warmup_steps: the first steps train without the auto-mask. From random weights the
    auto-mask can hide almost every pixel (the identity beats any random warp), and the networks
    then escape to infinite depth with an arbitrary pose; measured on the synthetic world (see
    `PretrainingOptions.automask_warmup_steps`; no default here: each job states its own, 200
    for the stream's pre-training, 300 for the protocol's and conf/pretrain.yaml's).

    augmentation: the training batches' flip and colour jitter (the authors pre-train with
    Monodepth2's; None trains on the triplets as they are), drawn from a generator seeded with
    `augmentation_seed`; validation never augments.

    Checkpoints carry that generator's state and torch's global one (the shuffling sampler draws
    each epoch's order from it), so a fit resumed from an epoch's checkpoint goes on as the
    uninterrupted one does, bit for bit (Lightning restores weights, optimiser and counters).
    """

    def __init__(
        self,
        depth_net: DepthNet,
        pose_net: PoseNet,
        loss: SelfSupervisedLoss,
        optimizer: OptimizerFactory,
        automask_warmup_steps: int,
        lr_scheduler: SchedulerFactory | None = None,
        log_images_every_n_steps: int = 100,
        num_logged_images: int = 2,
        lr_scheduler_interval: str = "epoch",
        augmentation: TripletAugmentation | None = None,
        augmentation_seed: int = 0,
    ) -> None:
        super().__init__()
        if automask_warmup_steps < 0:
            raise ValueError(f"automask_warmup_steps must be >= 0, got {automask_warmup_steps}")
        self.depth_net = depth_net
        self.pose_net = pose_net
        self.loss = loss
        self.automask_warmup_steps = automask_warmup_steps
        self.augmentation = augmentation
        self.augmentation_generator = torch.Generator().manual_seed(augmentation_seed)
        self.warmup_loss = copy.copy(loss)
        self.warmup_loss.automask = False
        self.optimizer_factory = optimizer
        self.lr_scheduler_factory = lr_scheduler
        self.log_images_every_n_steps = log_images_every_n_steps
        self.num_logged_images = num_logged_images
        if lr_scheduler_interval not in ("epoch", "step"):
            raise ValueError(
                f"lr_scheduler_interval must be epoch or step, got {lr_scheduler_interval!r}"
            )
        self.lr_scheduler_interval = lr_scheduler_interval

    def _shared_step(self, batch: Triplet, stage: str) -> torch.Tensor:
        warming_up = stage == "pretrain" and self.global_step < self.automask_warmup_steps
        loss = self.warmup_loss if warming_up else self.loss
        network_input = None
        if stage == "pretrain" and self.augmentation is not None:
            augmented = self.augmentation(batch, self.augmentation_generator)
            batch, network_input = augmented.loss_input, augmented.network_input
        prediction = forward_triplet(
            self.depth_net, self.pose_net, loss, batch, network_input=network_input
        )
        terms = prediction.terms
        on_step = stage == "pretrain"
        metrics = {
            f"{stage}/loss": terms.total,
            f"{stage}/photometric": terms.photometric,
            f"{stage}/smoothness": terms.smoothness,
            f"{stage}/velocity": terms.velocity,
            f"{stage}/automask_fraction": terms.automask_fraction,
        }
        self.log_dict(  # epoch means (validation) are averaged over DDP ranks
            metrics,
            on_step=on_step,
            on_epoch=not on_step,
            batch_size=batch.batch_size,
            sync_dist=not on_step,
        )
        if on_step and self.log_images_every_n_steps > 0:
            if self.global_step % self.log_images_every_n_steps == 0 and self.loggers:
                n = min(self.num_logged_images, batch.batch_size)
                log_image_pairs(
                    self.loggers,
                    f"{stage}/depth",
                    batch.target[:n],
                    prediction.depth.disparities[0][:n],
                    self.global_step,
                )
        return terms.total

    def training_step(self, batch: Triplet, batch_idx: int) -> torch.Tensor:
        loss = self._shared_step(batch, "pretrain")
        self.log("pretrain/lr", self.optimizers().param_groups[0]["lr"], on_step=True)
        return loss

    def validation_step(self, batch: Triplet, batch_idx: int) -> torch.Tensor:
        return self._shared_step(batch, "val")

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["random_states"] = {
            "torch": torch.get_rng_state(),
            "augmentation": self.augmentation_generator.get_state(),
        }

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        states = checkpoint.get("random_states")
        if states is None:
            log.warning(
                "the checkpoint holds no random states (written by an earlier version): the "
                "resumed fit shuffles and augments differently from the uninterrupted one"
            )
            return
        torch.set_rng_state(states["torch"])
        self.augmentation_generator.set_state(states["augmentation"])

    def configure_optimizers(self):
        optimizer = self.optimizer_factory(self.parameters())
        if self.lr_scheduler_factory is None:
            return optimizer
        scheduler = self.lr_scheduler_factory(optimizer)
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "interval": self.lr_scheduler_interval},
        }
