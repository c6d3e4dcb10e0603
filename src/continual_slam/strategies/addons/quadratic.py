"""The importance-weighted pull towards earlier weights that EWC, SI and MAS share.

    L = weight * sum_k Omega_k (theta_k - theta*_k)^2
over the learner's adapting parameters. At each scene end the scene's importance is merged,
Omega <- decay * Omega + Omega_scene, and theta* becomes the current weights; before the first
scene end the penalty is zero. The methods differ in how they estimate Omega_scene.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.strategies.addons.base import StrategyAddon, trainable_parameters


class QuadraticPenaltyAddon(StrategyAddon):
    """Base of EWC, SI and MAS: `weight` and `decay` as in the module docstring; subclasses
    call `consolidate` with their scene importance at the scene end."""

    def __init__(self, weight: float, decay: float = 1.0) -> None:
        self.weight = weight
        self.decay = decay
        self.importance: dict[str, Tensor] = {}  # Omega
        self.anchor: dict[str, Tensor] = {}  # theta*

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        if not self.penalty_active:
            return prediction.terms.total.new_zeros(())
        return self.penalty(learner)

    def penalty(self, learner: Learner) -> Tensor:
        """The penalty at the learner's weights now (while `penalty_active`)."""
        terms = (
            (self.importance[name] * (parameter - self.anchor[name]) ** 2).sum()
            for name, parameter in trainable_parameters(learner).items()
        )
        return self.weight * summed_in_order(terms)

    @property
    def penalty_active(self) -> bool:
        """Whether the penalty is non-zero: after the first scene end, with a weight."""
        return bool(self.importance) and self.weight != 0

    def penalty_gradient(self, name: str, parameter: Tensor) -> Tensor:
        """d L / d theta of the parameter `name`, 2 weight Omega (theta - theta*), while
        `penalty_active`."""
        return (2 * self.weight * self.importance[name] * (parameter - self.anchor[name])).detach()

    def consolidate(self, learner: Learner, scene_importance: dict[str, Tensor]) -> None:
        """Omega <- decay * Omega + scene_importance; theta* <- the learner's weights now."""
        for name, parameter in trainable_parameters(learner).items():
            previous = self.importance.get(name)
            merged = scene_importance[name]
            self.importance[name] = merged if previous is None else self.decay * previous + merged
            self.anchor[name] = parameter.detach().clone()

    def state_dict(self) -> dict:
        return {"importance": dict(self.importance), "anchor": dict(self.anchor)}

    def load_state_dict(self, state: dict) -> None:
        self.importance = {k: v.clone() for k, v in state["importance"].items()}
        self.anchor = {k: v.clone() for k, v in state["anchor"].items()}


def summed_in_order(terms) -> Tensor:
    """The terms' sum, added one after another (the order, and so the rounding, of a plain
    loop: the penalties' values do not depend on how they are written)."""
    total = None
    for term in terms:
        total = term if total is None else total + term
    return total


class SceneMean:
    """A per-parameter mean over one scene's samples (EWC: squared gradients per update; MAS:
    output sensitivities per frame): `reset` at the scene start, `add` per sample, `mean` at the
    scene end (None without samples). Its state belongs to the in-scene checkpoint."""

    def __init__(self) -> None:
        self.sums: dict[str, Tensor] = {}
        self.count = 0

    def reset(self, learner: Learner) -> None:
        self.sums = {n: torch.zeros_like(p) for n, p in trainable_parameters(learner).items()}
        self.count = 0

    def add(self, samples: dict[str, Tensor]) -> None:
        for name, sample in samples.items():
            self.sums[name] += sample
        self.count += 1

    def mean(self) -> dict[str, Tensor] | None:
        return {n: s / self.count for n, s in self.sums.items()} if self.count else None

    def state_dict(self) -> dict:
        return {"sums": {k: v.clone() for k, v in self.sums.items()}, "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        self.sums = {k: v.clone() for k, v in state["sums"].items()}
        self.count = int(state["count"])

    def follow_device(self, device: torch.device) -> None:
        self.sums = {k: v.to(device) for k, v in self.sums.items()}
