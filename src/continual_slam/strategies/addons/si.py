"""Synaptic intelligence (Zenke, Poole and Ganguli 2017): importance from the loss's path integral.

While a scene adapts, every optimiser step adds to each parameter's running contribution
    omega_k += -g_k * delta_theta_k,
the gradient of the learner's loss without this penalty times the step's change of the
parameter (a first-order share of the loss decrease the parameter brought). At the scene end
    Omega_k <- Omega_k + max(omega_k / (Delta_k^2 + xi), 0),   Delta_k = theta_k(end - start),
theta* becomes the current weights, omega restarts at zero, and later updates add
    L_si = c * sum_k Omega_k (theta_k - theta*_k)^2.
The penalty's own gradient, 2 c Omega (theta - theta*), is subtracted before the path integral,
so omega uses the loss without it at no extra pass.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import trainable_parameters
from continual_slam.strategies.addons.quadratic import QuadraticPenaltyAddon
from continual_slam.strategies.base import SceneInfo


@ADDONS.register("si")
class SiAddon(QuadraticPenaltyAddon):
    """Synaptic intelligence (Zenke et al. 2017): importance from the loss's path integral.
    si_c: the penalty's weight c; xi: the damping of the importance's denominator."""

    def __init__(self, si_c: float = 1.0, xi: float = 1e-3) -> None:
        if si_c < 0 or xi <= 0:
            raise ValueError("si_c must be >= 0 and xi > 0")
        super().__init__(weight=si_c)
        self.si_c = si_c
        self.xi = xi
        self._path: dict[str, Tensor] = {}  # omega of this scene
        self._scene_start: dict[str, Tensor] = {}
        self._pending: tuple[dict[str, Tensor], dict[str, Tensor]] | None = None

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        parameters = trainable_parameters(learner)
        self._path = {n: torch.zeros_like(p) for n, p in parameters.items()}
        self._scene_start = {n: p.detach().clone() for n, p in parameters.items()}
        self._pending = None

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        self._integrate(learner)  # the previous step's change is known now
        parameters = trainable_parameters(learner)
        if self.penalty_active:  # a new tensor: the gradient of the loss without the penalty
            loss_gradients = {
                n: g.detach() - self.penalty_gradient(n, parameters[n])
                for n, g in gradients.items()
            }
        else:
            loss_gradients = {n: g.detach().clone() for n, g in gradients.items()}
        before = {name: parameters[name].detach().clone() for name in gradients}
        self._pending = (loss_gradients, before)
        return gradients

    def after_frame(self, learner: Learner, online: Triplet) -> None:
        self._integrate(learner)

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        self._integrate(learner)
        # clamped at zero as the SI authors' code does: a parameter whose steps raised the loss
        # on balance (omega < 0) is not important, rather than rewarded for moving
        scene_importance = {
            name: (
                self._path[name] / ((parameter.detach() - self._scene_start[name]) ** 2 + self.xi)
            ).clamp_min(0)
            for name, parameter in trainable_parameters(learner).items()
        }
        self.consolidate(learner, scene_importance)

    def _integrate(self, learner: Learner) -> None:
        """Add the last recorded step to omega: -g * (theta now - theta before the step)."""
        if self._pending is None:
            return
        loss_gradients, before = self._pending
        parameters = trainable_parameters(learner)
        for name, gradient in loss_gradients.items():
            self._path[name] -= gradient * (parameters[name].detach() - before[name])
        self._pending = None

    def scene_state_dict(self) -> dict:
        pending = None
        if self._pending is not None:
            pending = [{k: v.clone() for k, v in part.items()} for part in self._pending]
        return {
            "path": {k: v.clone() for k, v in self._path.items()},
            "scene_start": {k: v.clone() for k, v in self._scene_start.items()},
            "pending": pending,
        }

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self._path = {k: v.clone() for k, v in state["path"].items()}
        self._scene_start = {k: v.clone() for k, v in state["scene_start"].items()}
        pending = state["pending"]
        self._pending = (
            None
            if pending is None
            else tuple({k: v.clone() for k, v in part.items()} for part in pending)
        )
