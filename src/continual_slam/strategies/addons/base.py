"""StrategyAddon: one continual-learning method attached to one learner of any strategy.

A strategy carries add-ons per learner (`addons={"generalizer": {"ewc": EwcAddon()}}`; from
Hydra: `+addon@strategy.addons.generalizer.ewc=ewc`). After each of the strategy's own hooks the
learner's add-ons run in their listed order, and each passes its result on by returning it:

    on_scene_start(learner, scene)                        after the strategy's (weights are set)
    batch = prepare_batch(learner, batch, online)         chained after the strategy's batch
    loss += extra_loss(learner, batch, prediction)        summed with the strategy's
    gradients = after_backward(learner, gradients)        chained; what the last one returns is
                                                          what the optimiser steps on
    after_frame(learner, online)                          after the strategy's
    on_scene_end(learner, scene)                          before the strategy's

`on_attach(strategy, learner)` runs once when the strategy takes the add-on. An add-on never
changes the strategy or the learner itself (its gradients go back by return
value); what it keeps is its own, saved under its name in the strategy's state (`state_dict`,
between scenes) and in-scene checkpoints (`scene_state_dict`, built at scene start).
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.strategies.base import SceneInfo


def trainable_parameters(learner: Learner) -> dict[str, Tensor]:
    """The learner's adapting parameters by name (the frozen encoders left out)."""
    return {n: p for n, p in learner.named_parameters() if p.requires_grad}


class StrategyAddon:
    """Base class of add-ons; every hook defaults to doing nothing (see the module docstring).

    `scene`: the scene running, set by the strategy before on_scene_start and before
    load_scene_state_dict (so an add-on resumed inside a scene knows it too), None between
    scenes."""

    scene: SceneInfo | None = None
    #: what the add-on does to the learner's batch: None (nothing), "replaces_replay" (rebuilds
    #: the strategy's replayed samples: MIR), "appends" (adds samples of its own after the batch
    #: it is given, indexing them: DER), "replay_as_memory" (takes every sample after the online
    #: one as its memory and trains on the online one: A-GEM); `check_addon_order` refuses the
    #: orders in which one would break another
    batch_role: str | None = None

    def on_attach(self, strategy, learner: Learner) -> None:
        """Once, when the strategy takes the add-on for `learner`: what it may read of the
        strategy (e.g. its replay buffer), or a ValueError if it cannot work with it."""

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        """The learner's weights are those of the scene's start (after the strategy's hook)."""

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        """The batch the learner adapts on; `online` (B = 1) is at index 0 of `batch`."""
        return batch

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        """A term added to the learner's loss (a scalar tensor)."""
        return prediction.terms.total.new_zeros(())

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        """`gradients`: the adapting parameters' (by name) after the backward pass, before the
        optimiser step; returns those the step uses (the same tensors unless it changes them)."""
        return gradients

    def after_frame(self, learner: Learner, online: Triplet) -> None:
        """Once per used frame, after all learners' updates and the strategy's hook."""

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        """After the scene's last frame, before the strategy's hook."""

    def state_dict(self) -> dict:
        """What must survive between scenes (tensors and plain values)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Restore what `state_dict` returned."""

    def scene_state_dict(self) -> dict:
        """What on_scene_start and the frames so far built inside the scene."""
        return {}

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        """Resume inside a scene (after load_state_dict), in place of on_scene_start."""

    def counters(self) -> dict[str, int]:
        """Counts the add-on keeps over the run (e.g. A-GEM's projected steps), by name: the
        online loop records each frame's increase (frames.csv `<learner>_<addon>_<name>`) and
        each scene's sum (metrics.json)."""
        return {}

    def follow_device(self, device: torch.device) -> None:
        """Move what the add-on keeps to its learner's `device`; the strategy calls it after
        on_scene_start and load_scene_state_dict (saved state loads on the CPU, the learners may
        sit on a GPU). By default every attribute that is a tensor, or a dict, list or tuple of
        them, moves, and an attribute with a `follow_device` method of its own is asked to;
        the rest (a replay buffer, random generators, modules built from the learner) stays."""
        for name, value in vars(self).items():
            if hasattr(value, "follow_device") and value is not self:
                value.follow_device(device)
            else:
                setattr(self, name, tensors_to(value, device))


def tensors_to(value, device: torch.device):
    """`value` with the tensors in it (itself, or in nested dicts, lists and tuples) on
    `device`: the same object where nothing had to move, anything else as it is."""
    if isinstance(value, Tensor):
        return value.to(device)
    if isinstance(value, dict):
        moved = {key: tensors_to(item, device) for key, item in value.items()}
        return value if all(moved[key] is value[key] for key in value) else moved
    if isinstance(value, list | tuple):
        moved = [tensors_to(item, device) for item in value]
        unchanged = all(new is old for new, old in zip(moved, value, strict=True))
        return value if unchanged else type(value)(moved)
    return value


#: (role of an earlier add-on, role of a later one on the same learner) that cannot work, and why
_CONFLICTS = {
    ("appends", "replaces_replay"): "{b} rebuilds the batch's replayed samples and would drop "
    "the samples {a} appended (list {b} before {a})",
    ("appends", "replay_as_memory"): "{b} would take the samples {a} appends (of the current "
    "environment too) for its memory and not train on them",
    ("replay_as_memory", "appends"): "{a} would take the samples {b} appends (of the current "
    "environment too) for its memory and not train on them",
}


def check_addon_order(learner_name: str, addons: dict[str, StrategyAddon]) -> None:
    """Raise ValueError naming both add-ons where a learner's add-ons, in their listed order,
    would break one another's batch (their `batch_role`s); every other order works."""
    listed = list(addons.items())
    for position, (first, earlier) in enumerate(listed):
        for second, later in listed[position + 1 :]:
            reason = _CONFLICTS.get((earlier.batch_role, later.batch_role))
            if reason is not None:
                raise ValueError(
                    f"add-ons {first!r} and {second!r} on learner {learner_name!r} do not "
                    f"combine in this order: " + reason.format(a=first, b=second)
                )
