"""Elastic weight consolidation (Kirkpatrick et al. 2017) on the adapting parameters.

A CL baseline beyond the paper: one network adapts on online data only, and a quadratic penalty
keeps the parameters that mattered in earlier scenes close to their values then:
    L_ewc = (lambda / 2) * sum_i F_i (theta_i - theta*_i)^2.
The diagonal Fisher F is the empirical one, the mean squared gradient of the online loss over the
scene's updates, so it costs no extra passes. At each scene end it is merged into the running
Fisher (F <- decay * F + F_scene) and theta* becomes the current weights.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.strategies.base import ContinualStrategy, SceneInfo


@STRATEGIES.register("ewc")
class EwcStrategy(ContinualStrategy):
    """One network with an EWC penalty towards the weights of earlier scenes."""

    def __init__(self, *args, ewc_lambda: float = 100.0, fisher_decay: float = 1.0, **kwargs):
        super().__init__(*args, **kwargs)
        if ewc_lambda < 0 or not 0 <= fisher_decay <= 1:
            raise ValueError("ewc_lambda must be >= 0 and fisher_decay in [0, 1]")
        self.ewc_lambda = ewc_lambda
        self.fisher_decay = fisher_decay
        self.fisher: dict[str, Tensor] = {}
        self.anchor: dict[str, Tensor] = {}
        self._scene_fisher: dict[str, Tensor] = {}
        self._scene_updates = 0

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        return {"network": self.make_learner("network", depth_net, pose_net)}

    def odometry_learner(self) -> Learner:
        return self.learners["network"]

    def _trainable(self) -> dict[str, Tensor]:
        return {n: p for n, p in self.learners["network"].named_parameters() if p.requires_grad}

    def on_scene_start(self, scene: SceneInfo) -> None:
        super().on_scene_start(scene)
        self._scene_fisher = {n: torch.zeros_like(p) for n, p in self._trainable().items()}
        self._scene_updates = 0

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        penalty = prediction.terms.total.new_zeros(())
        if not self.fisher or self.ewc_lambda == 0:
            return penalty
        for name, parameter in self._trainable().items():
            penalty = penalty + (self.fisher[name] * (parameter - self.anchor[name]) ** 2).sum()
        return 0.5 * self.ewc_lambda * penalty

    def after_backward(self, learner: Learner) -> None:
        # The penalty's own gradient is in .grad too; it is zero at the anchor and small near it,
        # and leaving it in keeps this free of a second backward pass.
        for name, parameter in self._trainable().items():
            if parameter.grad is not None:
                self._scene_fisher[name] += parameter.grad.detach() ** 2
        self._scene_updates += 1

    def on_scene_end(self, scene: SceneInfo) -> None:
        if self._scene_updates:
            for name, parameter in self._trainable().items():
                scene_fisher = self._scene_fisher[name] / self._scene_updates
                previous = self.fisher.get(name)
                self.fisher[name] = (
                    scene_fisher
                    if previous is None
                    else self.fisher_decay * previous + scene_fisher
                )
                self.anchor[name] = parameter.detach().clone()
        super().on_scene_end(scene)

    def scene_state_dict(self) -> dict:
        return {
            **super().scene_state_dict(),
            "scene_fisher": {k: v.clone() for k, v in self._scene_fisher.items()},
            "scene_updates": self._scene_updates,
        }

    def load_scene_state_dict(self, state: dict) -> None:
        super().load_scene_state_dict(state)
        self._scene_fisher = {k: v.clone() for k, v in state["scene_fisher"].items()}
        self._scene_updates = int(state["scene_updates"])

    def extra_state(self) -> dict:
        return {"fisher": dict(self.fisher), "anchor": dict(self.anchor)}

    def load_extra_state(self, state: dict) -> None:
        self.fisher = {k: v.clone() for k, v in state["fisher"].items()}
        self.anchor = {k: v.clone() for k, v in state["anchor"].items()}
