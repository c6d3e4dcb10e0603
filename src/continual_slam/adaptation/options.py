"""The online adaptation's options: one typed definition, one default each.

`AdaptationOptions` is the `adaptation:` node of `python train.py` (registered in Hydra's
ConfigStore as `adaptation/base`, so `adaptation.update_cycles=abc` fails with the field's type
in the message) and what the deployment library and `SceneAdaptation` take from Python:

    >>> options = AdaptationOptions(update_cycles=3)
    >>> options.min_distance_m, options.asynchronous.enabled
    (0.2, False)
    >>> AdaptationOptions(update_cycles=0)
    Traceback (most recent call last):
    ...
    ValueError: adaptation.update_cycles must be at least 1, got 0

The module imports nothing heavy: Hydra's plugin scan imports it to register the schema.
Checks that need other config groups (loss scales against `loss.num_scales`, registered
components) live in `continual_slam.deploy.validation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

#: adaptation.autocast's values (the torch dtype's name; None: no autocast)
AUTOCAST_DTYPES = (None, "bfloat16", "float16")


def default_optimizer() -> dict[str, Any]:
    """The paper's Adam (lr 1e-4) as a partial config: the online updates' and the stream
    pre-training's default."""
    # foreach None: torch's choice, the per-tensor loop on CPU (faster there than the foreach
    # kernels: 0.84 against 1.0 s/frame at 32x96) and foreach on CUDA; both the same arithmetic
    # bit for bit (tests/deploy/test_config_schema.py checks the equality)
    return {
        "_target_": "torch.optim.Adam",
        "_partial_": True,
        "lr": 1.0e-4,
        "betas": [0.9, 0.999],
        "foreach": None,
    }


@dataclass
class AsynchronousOptions:
    """CoVIO-style mode: poses at once from the current weights, the update cycles in a worker
    thread behind the camera (`continual_slam.adaptation.asynchronous`).

    - `enabled`: off by default (the synchronous step is reproducible bit for bit, this is not).
    - `max_lag_frames`: a pose waits for the updates when its weights are older than this many used
      frames (>= 1: a frame's own updates always come after its pose).
    - `realtime`: feed the frames at their timestamps' pace, as a live camera does.
    """

    enabled: bool = False
    max_lag_frames: int = 10
    realtime: bool = True

    def __post_init__(self) -> None:
        if self.max_lag_frames < 1:
            raise ValueError(
                "adaptation.asynchronous.max_lag_frames must be at least 1 (a pose cannot wait "
                f"for its own frame's updates), got {self.max_lag_frames}"
            )


@dataclass
class AdaptiveCyclesOptions:
    """Adaptive update cycles (`continual_slam.adaptation.adaptive_cycles`): a learner's cycles on a
    frame stop once the last step lowered its loss by less than a fraction of it.

    - `enabled`: off by default (the paper's fixed c).
    - `min_relative_decrease`: stop when (loss before the step - loss after) / loss before is
      below this; the loss is the learner's whole update loss on its batch.
    - `min_cycles`: steps taken before the rule applies (1 <= min_cycles <= update_cycles).
    - `learners`: the learners that stop early, by name (None: every updating learner; the
      others keep update_cycles).
    """

    enabled: bool = False
    min_relative_decrease: float = 0.01
    min_cycles: int = 1
    learners: list[str] | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_relative_decrease < float("inf"):
            raise ValueError(
                "adaptation.adaptive_cycles.min_relative_decrease must be finite and "
                f"non-negative, got {self.min_relative_decrease}"
            )
        if self.min_cycles < 1:
            raise ValueError(
                f"adaptation.adaptive_cycles.min_cycles must be at least 1, got {self.min_cycles}"
            )


@dataclass
class AdaptationOptions:
    """How a strategy adapts online to each incoming frame.

    - `update_cycles`: c in the paper, optimiser steps per learner and used frame (at most, with
      `adaptive_cycles`).
    - `min_distance_m`: frames are skipped until the robot drove this far (the paper: 0.2 m).
    - `freeze_encoders`: the encoders stay fixed online (the paper); false adapts them too.
    - `fast_path`: exact reuse of what the frozen encoders and the images give across update
      cycles, triplets and learners (`continual_slam.adaptation.fast_path`); false: the naive step.
    - `split_replay`: fast path: replay batches take the online sample from the cache and encode
      only the replayed ones (exact up to rounding).
    - `channels_last`: fast path: the networks in channels-last memory (the same arithmetic, summed
      in another order). docs/performance.md measures both.
    - `loss_scales`: an approximation, e.g. [0]: the online loss on these scales only (None: all of
      `loss.num_scales`, as the paper).
    - `automask`: the online loss's auto-mask (None: `loss.automask`; the authors: on). Off by
      default: with it a wrong pose (a turn carried past its corner or into the next scene)
      warps worse than the identity, so exactly the pixels that would correct it are masked
      and the error persists (docs/fidelity.md measures both). Pre-training keeps its own.
    - `num_workers`: DataLoader workers decoding frames ahead of the online loop.
    - `checkpoint_every_frames`: an in-scene checkpoint after every N incoming frames (0: only after
      each scene); a killed run resumes there, ending bit-identical on CPU.
    - `max_speed_mps`: speed readings above it (or negative, NaN) are replaced by the last valid one
      and counted (`continual_slam.adaptation.input_guard`).
    - `max_consecutive_faults`: updates in a row with a non-finite loss or gradient (each
      skipped and counted) before the scene stops with NumericalFaultError.
    - `mmap_threshold_bytes`: e.g. 1048576: glibc mmaps every tensor of 1 MiB and more, so freed
      ones leave the resident set at once, but steps get slower (None: glibc's dynamic
      threshold; `continual_slam.allocator`).
    - `release_heap_after_scene`: give free heap pages back (malloc_trim) after each scene.
    - `autocast`: "bfloat16" or "float16": the networks' forward and backward online run under
      torch.autocast in that precision (their outputs, the geometry and the loss in float32);
      None: float32 throughout. Meant for GPUs; this project's CPUs have no bf16 units.
    - `adaptive_cycles`: see AdaptiveCyclesOptions.
    - `asynchronous`: see AsynchronousOptions.
    - `optimizer`: the learners' optimiser as a Hydra `_partial_` spec (used where the strategy is
      built from a config; a strategy built in Python takes an OptimizerFactory).
    """

    update_cycles: int = 5
    min_distance_m: float = 0.2
    freeze_encoders: bool = True
    fast_path: bool = True
    split_replay: bool = False
    channels_last: bool = False
    loss_scales: list[int] | None = None
    automask: bool | None = False
    num_workers: int = 0
    checkpoint_every_frames: int = 0
    max_speed_mps: float = 70.0
    max_consecutive_faults: int = 10
    mmap_threshold_bytes: int | None = None
    release_heap_after_scene: bool = True
    autocast: str | None = None
    adaptive_cycles: AdaptiveCyclesOptions = field(default_factory=AdaptiveCyclesOptions)
    asynchronous: AsynchronousOptions = field(default_factory=AsynchronousOptions)
    optimizer: Any = field(default_factory=default_optimizer)

    def __post_init__(self) -> None:
        at_least = {"update_cycles": 1, "max_consecutive_faults": 1, "checkpoint_every_frames": 0}
        for name, minimum in at_least.items():
            if getattr(self, name) < minimum:
                raise ValueError(
                    f"adaptation.{name} must be at least {minimum}, got {getattr(self, name)}"
                )
        if self.autocast not in AUTOCAST_DTYPES:
            raise ValueError(
                f"adaptation.autocast must be one of {list(AUTOCAST_DTYPES)}, got {self.autocast!r}"
            )
        if self.adaptive_cycles.min_cycles > self.update_cycles:
            raise ValueError(
                "adaptation.adaptive_cycles.min_cycles must not exceed adaptation.update_cycles "
                f"({self.update_cycles}), got {self.adaptive_cycles.min_cycles}"
            )
        if self.min_distance_m < 0:
            raise ValueError(
                f"adaptation.min_distance_m must be non-negative, got {self.min_distance_m}"
            )
        if not self.max_speed_mps > 0:
            raise ValueError(f"adaptation.max_speed_mps must be positive, got {self.max_speed_mps}")
        if self.num_workers < 0:
            raise ValueError(f"adaptation.num_workers must be non-negative, got {self.num_workers}")
        if not self.fast_path and (self.split_replay or self.channels_last):
            raise ValueError(
                "adaptation.split_replay and adaptation.channels_last are options of the fast "
                "path; they need adaptation.fast_path=true"
            )
        if self.loss_scales is not None and (
            not self.loss_scales or len(set(self.loss_scales)) != len(self.loss_scales)
        ):
            raise ValueError(
                f"adaptation.loss_scales must list distinct scales, or be None; got "
                f"{self.loss_scales}"
            )
