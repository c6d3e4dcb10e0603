"""Elastic weight consolidation (Kirkpatrick et al. 2017) and online EWC (Schwarz et al. 2018).

A quadratic penalty keeps the parameters that mattered in earlier scenes close to their values
then. The diagonal Fisher F is the empirical one, the mean squared gradient of the learner's
loss over the scene's updates, without the penalty's own gradient (subtracted analytically, so
it costs no extra passes). Two modes:

- `online` (default): one anchor for all earlier scenes,
      L_ewc = (lambda / 2) * sum_i F_i (theta_i - theta*_i)^2,
  with F <- gamma * F + F_scene and theta* <- the current weights at each scene end: with
  gamma = 1 the Fisher is the sum of the scenes' at the last scene's weights, with gamma < 1
  online EWC's decaying Fisher (Schwarz et al.).
- `separate`: Kirkpatrick's penalty, one anchor and Fisher per finished scene,
      L_ewc = (lambda / 2) * sum_s sum_i F_s,i (theta_i - theta*_s,i)^2,
  kept within `max_bytes` (their tensors' bytes; the oldest scenes are dropped first and
  counted, as a replay buffer's byte budget evicts).
"""

from __future__ import annotations

from typing import Literal

from torch import Tensor

from continual_slam.learning import Learner
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import trainable_parameters
from continual_slam.strategies.addons.quadratic import (
    QuadraticPenaltyAddon,
    SceneMean,
    summed_in_order,
)
from continual_slam.strategies.base import SceneInfo

EWC_MODES = ("online", "separate")


@ADDONS.register("ewc")
class EwcAddon(QuadraticPenaltyAddon):
    """Elastic weight consolidation (Kirkpatrick et al. 2017): a Fisher-weighted pull to the
    weights of earlier scenes. ewc_lambda: the penalty's weight; mode: "online" (one anchor, a
    running Fisher with decay `fisher_decay`: 1 sums, < 1 is online EWC) or "separate" (an
    anchor and Fisher per scene, at most `max_bytes` of them); `importance` holds the running
    F, `scene_penalties` the separate ones."""

    def __init__(
        self,
        ewc_lambda: float = 100.0,
        fisher_decay: float = 1.0,
        mode: Literal["online", "separate"] = "online",
        max_bytes: int | None = None,
    ) -> None:
        if ewc_lambda < 0 or not 0 <= fisher_decay <= 1:
            raise ValueError("ewc_lambda must be >= 0 and fisher_decay in [0, 1]")
        if mode not in EWC_MODES:
            raise ValueError(f"ewc mode must be one of {list(EWC_MODES)}, got {mode!r}")
        if mode == "separate" and fisher_decay != 1:
            raise ValueError("fisher_decay is the online mode's; mode=separate keeps each scene's")
        if max_bytes is not None and (mode != "separate" or max_bytes <= 0):
            raise ValueError("max_bytes bounds mode=separate's scenes and must be positive")
        super().__init__(weight=0.5 * ewc_lambda, decay=fisher_decay)
        self.ewc_lambda = ewc_lambda
        self.mode = mode
        self.max_bytes = max_bytes
        #: mode=separate: per finished scene {"fisher": F_s, "anchor": theta*_s}, oldest first
        self.scene_penalties: list[dict[str, dict[str, Tensor]]] = []
        self.dropped_scenes = 0  # mode=separate: scenes dropped for the byte budget
        self._scene_fisher = SceneMean()  # F_scene: squared gradients per update

    def on_attach(self, strategy, learner: Learner) -> None:
        if self.max_bytes is not None:
            one_scene = 2 * sum(p.nbytes for p in trainable_parameters(learner).values())
            if one_scene > self.max_bytes:
                raise ValueError(
                    f"ewc max_bytes {self.max_bytes} is less than one scene's Fisher and anchor "
                    f"on learner {learner.name!r} ({one_scene} bytes)"
                )

    @property
    def penalty_active(self) -> bool:
        if self.mode == "online":
            return super().penalty_active
        return bool(self.scene_penalties) and self.weight != 0

    def penalty(self, learner: Learner) -> Tensor:
        if self.mode == "online":
            return super().penalty(learner)
        parameters = trainable_parameters(learner)
        terms = (
            (kept["fisher"][name] * (parameter - kept["anchor"][name]) ** 2).sum()
            for kept in self.scene_penalties
            for name, parameter in parameters.items()
        )
        return self.weight * summed_in_order(terms)

    def penalty_gradient(self, name: str, parameter: Tensor) -> Tensor:
        if self.mode == "online":
            return super().penalty_gradient(name, parameter)
        return sum(
            2 * self.weight * kept["fisher"][name] * (parameter - kept["anchor"][name])
            for kept in self.scene_penalties
        ).detach()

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
        if fisher is None:
            return
        if self.mode == "online":
            self.consolidate(learner, fisher)
            return
        anchor = {n: p.detach().clone() for n, p in trainable_parameters(learner).items()}
        self.scene_penalties.append({"fisher": fisher, "anchor": anchor})
        while self.max_bytes is not None and self._kept_bytes() > self.max_bytes:
            self.scene_penalties.pop(0)
            self.dropped_scenes += 1

    def _kept_bytes(self) -> int:
        return sum(
            t.nbytes
            for kept in self.scene_penalties
            for part in kept.values()
            for t in part.values()
        )

    def counters(self) -> dict[str, int]:
        if self.mode == "online":
            return {}
        return {"scenes_kept": len(self.scene_penalties), "scenes_dropped": self.dropped_scenes}

    def state_dict(self) -> dict:
        return {
            **super().state_dict(),
            "scene_penalties": [
                {part: dict(tensors) for part, tensors in kept.items()}
                for kept in self.scene_penalties
            ],
            "dropped_scenes": self.dropped_scenes,
        }

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.scene_penalties = [
            {part: {k: v.clone() for k, v in tensors.items()} for part, tensors in kept.items()}
            for kept in state.get("scene_penalties", [])
        ]
        self.dropped_scenes = int(state.get("dropped_scenes", 0))

    def scene_state_dict(self) -> dict:
        return self._scene_fisher.state_dict()

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self._scene_fisher.load_state_dict(state)


@ADDONS.register("online_ewc")
class OnlineEwcAddon(EwcAddon):
    """Online EWC (Schwarz et al. 2018): EWC whose running Fisher decays, gamma < 1."""

    def __init__(self, ewc_lambda: float = 100.0, fisher_decay: float = 0.9) -> None:
        super().__init__(ewc_lambda, fisher_decay)
