"""The batch job's driver of online adaptation: a LightningModule whose training step is one
incoming frame, handed to the plain per-frame step (`continual_slam.adaptation.scene`)."""

from __future__ import annotations

import lightning as L
import torch

from continual_slam.adaptation.frames import UnreadableFrame
from continual_slam.adaptation.scene import SceneAdaptation, UpdateCalls
from continual_slam.data.types import Frame


class OnlineAdaptationModule(L.LightningModule):
    """Runs a SceneAdaptation under a Lightning Trainer with manual optimisation: the scene's
    start at `on_train_start`, one `step` per training step (a DataLoader of the scene's frames,
    batch_size=None: `continual_slam.adaptation.frames.SceneFrames`), its end at
    `on_train_end`. The strategy's learners are registered here, so they follow the Trainer's
    device; the update cycles' backward pass and optimiser steps go through Lightning
    (`manual_backward`, its optimizer wrappers: the precision plugin's scaling), and the
    per-frame scalars reach the Trainer's loggers. Everything else is the adaptation's: read
    results from `module.adaptation`."""

    def __init__(self, adaptation: SceneAdaptation) -> None:
        super().__init__()
        self.automatic_optimization = False
        self.adaptation = adaptation
        self.learners = adaptation.strategy.learners
        adaptation.updates = _LightningUpdates(self)

    def configure_optimizers(self):
        return [learner.optimizer for learner in self.adaptation.strategy.updating_learners()]

    def on_train_start(self) -> None:
        self.adaptation.loggers = list(self.loggers)
        self.adaptation.start()

    def on_train_end(self) -> None:
        self.adaptation.end()

    def training_step(self, frame: Frame | UnreadableFrame, frame_number: int) -> None:
        self.adaptation.step(frame)
        frames_used = float(self.adaptation.frames_used)
        self.log("frames_used", frames_used, prog_bar=True, logger=False)


class _LightningUpdates(UpdateCalls):
    """Backward through `manual_backward`, optimiser steps through the Trainer's wrappers."""

    def __init__(self, module: OnlineAdaptationModule) -> None:
        self.module = module

    def backward(self, loss: torch.Tensor) -> None:
        self.module.manual_backward(loss)

    def optimizer(self, learner):
        wrapped = self.module.optimizers()
        wrapped = wrapped if isinstance(wrapped, list) else [wrapped]
        for optimizer in wrapped:
            if optimizer.optimizer is learner.optimizer:
                return optimizer
        raise KeyError(f"the Trainer holds no optimizer of learner {learner.name!r}")
