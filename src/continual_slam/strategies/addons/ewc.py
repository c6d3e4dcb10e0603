"""Elastic weight consolidation (Kirkpatrick et al. 2017) and online EWC (Schwarz et al. 2018).

A quadratic penalty keeps the parameters that mattered in earlier scenes close to their values
then:
    L_ewc = (lambda / 2) * sum_i F_i (theta_i - theta*_i)^2.
The diagonal Fisher F is the empirical one, the mean squared gradient of the learner's loss
over the scene's updates, without the penalty's own gradient (subtracted analytically, so it
costs no extra passes). At each scene end it is merged into the running Fisher,
F <- gamma * F + F_scene, and theta* becomes the current weights: one anchor for all earlier
scenes, whose Fisher is the sum of theirs with gamma = 1 (not Kirkpatrick's one anchor per
task) and online EWC's decaying Fisher with gamma < 1 (Schwarz et al.).
"""

from __future__ import annotations

from torch import Tensor

from continual_slam.learning import Learner
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import trainable_parameters
from continual_slam.strategies.addons.quadratic import QuadraticPenaltyAddon, SceneMean
from continual_slam.strategies.base import SceneInfo


@ADDONS.register("ewc")
class EwcAddon(QuadraticPenaltyAddon):
    """Elastic weight consolidation (Kirkpatrick et al. 2017): a Fisher-weighted pull to the
    weights of earlier scenes. ewc_lambda: the penalty's weight; fisher_decay: gamma of the
    running Fisher (1: EWC, < 1: online EWC); `importance` holds F."""

    def __init__(self, ewc_lambda: float = 100.0, fisher_decay: float = 1.0) -> None:
        if ewc_lambda < 0 or not 0 <= fisher_decay <= 1:
            raise ValueError("ewc_lambda must be >= 0 and fisher_decay in [0, 1]")
        super().__init__(weight=0.5 * ewc_lambda, decay=fisher_decay)
        self.ewc_lambda = ewc_lambda
        self._scene_fisher = SceneMean()  # F_scene: squared gradients per update

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        self._scene_fisher.reset(learner)

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        # the gradients hold the penalty's own too (at lambda = 1e6 it multiplied the Fisher's
        # trace by 22): the Fisher is of the loss without it
        if self.penalty_active:
            parameters = trainable_parameters(learner)
            loss_gradients = {
                n: g.detach() - self.penalty_gradient(n, parameters[n])
                for n, g in gradients.items()
            }
        else:
            loss_gradients = {n: g.detach() for n, g in gradients.items()}
        self._scene_fisher.add({name: g**2 for name, g in loss_gradients.items()})
        return gradients

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        fisher = self._scene_fisher.mean()
        if fisher is not None:
            self.consolidate(learner, fisher)

    def scene_state_dict(self) -> dict:
        return self._scene_fisher.state_dict()

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self._scene_fisher.load_state_dict(state)


@ADDONS.register("online_ewc")
class OnlineEwcAddon(EwcAddon):
    """Online EWC (Schwarz et al. 2018): EWC whose running Fisher decays, gamma < 1."""

    def __init__(self, ewc_lambda: float = 100.0, fisher_decay: float = 0.9) -> None:
        super().__init__(ewc_lambda, fisher_decay)
