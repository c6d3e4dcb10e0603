"""Elastic weight consolidation (Kirkpatrick et al. 2017) and online EWC (Schwarz et al. 2018).

A quadratic penalty keeps the parameters that mattered in earlier scenes close to their values
then:
    L_ewc = (lambda / 2) * sum_i F_i (theta_i - theta*_i)^2.
The diagonal Fisher F is the empirical one, the mean squared gradient of the learner's loss over
the scene's updates, so it costs no extra passes. At each scene end it is merged into the
running Fisher, F <- gamma * F + F_scene, and theta* becomes the current weights: gamma = 1 is
EWC with one penalty per scene summed, gamma < 1 online EWC's decaying Fisher.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon
from continual_slam.strategies.base import SceneInfo


def trainable_parameters(learner: Learner) -> dict[str, Tensor]:
    """The learner's adapting parameters by name (the frozen encoders left out)."""
    return {n: p for n, p in learner.named_parameters() if p.requires_grad}


@ADDONS.register("ewc")
class EwcAddon(StrategyAddon):
    """Elastic weight consolidation (Kirkpatrick et al. 2017): a Fisher-weighted pull to the
    weights of earlier scenes. ewc_lambda: the penalty's weight; fisher_decay: gamma of the
    running Fisher (1: EWC, < 1: online EWC)."""

    def __init__(self, ewc_lambda: float = 100.0, fisher_decay: float = 1.0) -> None:
        if ewc_lambda < 0 or not 0 <= fisher_decay <= 1:
            raise ValueError("ewc_lambda must be >= 0 and fisher_decay in [0, 1]")
        self.ewc_lambda = ewc_lambda
        self.fisher_decay = fisher_decay
        self.fisher: dict[str, Tensor] = {}
        self.anchor: dict[str, Tensor] = {}
        self._scene_fisher: dict[str, Tensor] = {}
        self._scene_updates = 0

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        self._scene_fisher = {
            n: torch.zeros_like(p) for n, p in trainable_parameters(learner).items()
        }
        self._scene_updates = 0

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        penalty = prediction.terms.total.new_zeros(())
        if not self.fisher or self.ewc_lambda == 0:
            return penalty
        for name, parameter in trainable_parameters(learner).items():
            penalty = penalty + (self.fisher[name] * (parameter - self.anchor[name]) ** 2).sum()
        return 0.5 * self.ewc_lambda * penalty

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        # The penalty's own gradient is in them too; it is zero at the anchor and small near it,
        # and leaving it in keeps this free of a second backward pass.
        for name, gradient in gradients.items():
            self._scene_fisher[name] += gradient.detach() ** 2
        self._scene_updates += 1
        return gradients

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        if not self._scene_updates:
            return
        for name, parameter in trainable_parameters(learner).items():
            scene_fisher = self._scene_fisher[name] / self._scene_updates
            previous = self.fisher.get(name)
            self.fisher[name] = (
                scene_fisher if previous is None else self.fisher_decay * previous + scene_fisher
            )
            self.anchor[name] = parameter.detach().clone()

    def state_dict(self) -> dict:
        return {"fisher": dict(self.fisher), "anchor": dict(self.anchor)}

    def load_state_dict(self, state: dict) -> None:
        self.fisher = {k: v.clone() for k, v in state["fisher"].items()}
        self.anchor = {k: v.clone() for k, v in state["anchor"].items()}

    def scene_state_dict(self) -> dict:
        return {
            "scene_fisher": {k: v.clone() for k, v in self._scene_fisher.items()},
            "scene_updates": self._scene_updates,
        }

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self._scene_fisher = {k: v.clone() for k, v in state["scene_fisher"].items()}
        self._scene_updates = int(state["scene_updates"])


@ADDONS.register("online_ewc")
class OnlineEwcAddon(EwcAddon):
    """Online EWC (Schwarz et al. 2018): EWC whose running Fisher decays, gamma < 1."""

    def __init__(self, ewc_lambda: float = 100.0, fisher_decay: float = 0.9) -> None:
        super().__init__(ewc_lambda, fisher_decay)
