"""Memory aware synapses (Aljundi et al. 2018): importance from the outputs' sensitivity.

No labels and no loss are needed: a parameter matters as much as the learner's outputs change
when it moves. After each used frame's updates, on the online triplet,
    Omega_k,scene += | d/d theta_k  (||D||^2 + ||t||^2 + ||r||^2) |,
the squared L2 norms (means over their elements) of the scale-0 disparity D and the two poses'
translations t and axis-angles r (an extra forward and backward pass per frame). At the scene
end the scene's mean over its frames is added to Omega, theta* becomes the current weights, and
later updates add
    L_mas = lambda * sum_k Omega_k (theta_k - theta*_k)^2.
A parameter that does not reach the outputs gets Omega = 0.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import trainable_parameters
from continual_slam.strategies.addons.outputs import learner_outputs
from continual_slam.strategies.addons.quadratic import QuadraticPenaltyAddon, SceneMean
from continual_slam.strategies.base import SceneInfo


def output_sensitivity(learner: Learner, online: Triplet) -> dict[str, Tensor]:
    """| d (sum of the outputs' mean squares) / d theta | per trainable parameter (zeros for
    those the outputs do not depend on)."""
    parameters = trainable_parameters(learner)
    with torch.enable_grad():
        norm = sum(output.pow(2).mean() for output in learner_outputs(learner, online))
        gradients = torch.autograd.grad(norm, list(parameters.values()), allow_unused=True)
    return {
        name: torch.zeros_like(p) if g is None else g.detach().abs()
        for (name, p), g in zip(parameters.items(), gradients, strict=True)
    }


@ADDONS.register("mas")
class MasAddon(QuadraticPenaltyAddon):
    """Memory aware synapses (Aljundi et al. 2018): importance from the outputs' sensitivity.
    mas_lambda: the penalty's weight."""

    def __init__(self, mas_lambda: float = 1.0) -> None:
        if mas_lambda < 0:
            raise ValueError("mas_lambda must be >= 0")
        super().__init__(weight=mas_lambda)
        self.mas_lambda = mas_lambda
        self._scene_sensitivity = SceneMean()  # Omega_scene: per frame

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        self._scene_sensitivity.reset(learner)

    def after_frame(self, learner: Learner, online: Triplet) -> None:
        self._scene_sensitivity.add(output_sensitivity(learner, online))

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        sensitivity = self._scene_sensitivity.mean()
        if sensitivity is not None:
            self.consolidate(learner, sensitivity)

    def scene_state_dict(self) -> dict:
        return self._scene_sensitivity.state_dict()

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self._scene_sensitivity.load_state_dict(state)
