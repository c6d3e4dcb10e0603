"""The stream's pre-training options: one typed definition, one default each.

`PretrainingOptions` is the `pretraining:` node of `python train.py` (registered in Hydra's
ConfigStore as `pretraining/base`, so `pretraining.steps=abc` or an unknown key fails at
composition, naming the key) and what `continual_slam.deploy.pretraining` reads:

    >>> PretrainingOptions(steps=600).batch_size
    4
    >>> PretrainingOptions(run="sometimes")
    Traceback (most recent call last):
    ...
    ValueError: pretraining.run must be auto, always or never, got 'sometimes'

Which weights a pre-training produces is decided by every field except those in
`WEIGHTS_UNCHANGED_BY`; the cache digest (`pretraining.pretraining_digest`) takes all the others.
Like `continual_slam.adaptation.options`, the module imports nothing heavy (Hydra's plugin scan
imports it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import II

from continual_slam.adaptation.options import default_optimizer

RUN_CHOICES = ("auto", "always", "never")

#: the fields that do not change the pre-trained weights (all others enter the cache digest)
WEIGHTS_UNCHANGED_BY = frozenset(
    {"run", "log_images_every_n_steps", "seed_buffer", "buffer_samples", "cache", "cache_dir"}
)


def _augmentation() -> dict[str, Any]:
    # the authors' (Monodepth2's), per sample: the whole triplet mirrored; what the networks see
    # jittered (the loss compares the originals)
    return {
        "_target_": "continual_slam.data.augmentation.TripletAugmentation",
        "flip_probability": 0.5,
        "colour_jitter_probability": 0.5,
        "brightness": 0.2,
        "contrast": 0.2,
        "saturation": 0.2,
        "hue": 0.1,
    }


@dataclass
class PretrainingOptions:
    """The stream's first stage, self-supervised on `stream.pretraining_scenes`.

    - `run`: auto (only when `model.weights` is unset), always or never.
    - `seed`: the pre-training's own seed (the run's `seed` by default); replicates of a
      deployment that vary `seed` alone share one pre-training (and its cache) by fixing it.
    - `steps`: optimiser steps (batches); the protocol takes 1000, 200 were too few for the
      metric scale.
    - `batch_size`: triplets per step.
    - `min_distance_m`: keyframe triplets as deployment sees them (`adaptation.min_distance_m`).
    - `automask_warmup_steps`: the first steps train without the auto-mask: from random weights it
      hides almost every pixel (the identity beats any random warp) and the networks escape to
      infinite depth with a constant pose (with it from the first step a pre-training learnt a
      backward pose).
    - `augmentation`: a `TripletAugmentation` config (the authors'), or None: none.
    - `log_images_every_n_steps`: image panels to the loggers (0: none).
    - `optimizer`: a partial optimiser config, the online one's by default: the paper's rate
      (at 1e-3 the PoseNet learns the metric scale fast but settled on sideways motion, which
      online adaptation did not undo; at 1e-4 it starts at millimetre steps and the online loop
      learns scale and direction in the first scene).
    - `lr_scheduler`: a partial scheduler config stepped per batch (e.g. CosineAnnealingLR with
      `T_max: ${pretraining.steps}`), or None.
    - `seed_buffer`: the pre-training triplets seed the replay buffer (paper: Cityscapes);
      `buffer_samples`: at most this many of them, evenly spread (None: all).
    - `cache`: reuse weights pre-trained with the same settings (any strategy); `cache_dir`:
      where (None: $XDG_CACHE_HOME/continual_slam/pretrained).
    """

    run: str = "auto"
    seed: int = II("seed")
    steps: int = 800
    batch_size: int = 4
    min_distance_m: float = II("adaptation.min_distance_m")
    automask_warmup_steps: int = 200
    augmentation: Any = field(default_factory=_augmentation)
    log_images_every_n_steps: int = 100
    optimizer: Any = field(default_factory=default_optimizer)
    lr_scheduler: Any = None
    seed_buffer: bool = True
    buffer_samples: int | None = None
    cache: bool = True
    cache_dir: str | None = None

    def __post_init__(self) -> None:
        if self.run not in RUN_CHOICES:
            raise ValueError(f"pretraining.run must be auto, always or never, got {self.run!r}")
        if self.steps < 1 or self.batch_size < 1:
            raise ValueError(
                "pretraining.steps and pretraining.batch_size must be at least 1, got "
                f"{self.steps} and {self.batch_size} (pretraining.run=never skips it)"
            )
        if self.automask_warmup_steps < 0 or self.log_images_every_n_steps < 0:
            raise ValueError(
                "pretraining.automask_warmup_steps and pretraining.log_images_every_n_steps must "
                f"be non-negative, got {self.automask_warmup_steps} and "
                f"{self.log_images_every_n_steps}"
            )
        if self.buffer_samples is not None and self.buffer_samples < 1:
            raise ValueError(
                f"pretraining.buffer_samples must be at least 1 or null, got {self.buffer_samples}"
            )
