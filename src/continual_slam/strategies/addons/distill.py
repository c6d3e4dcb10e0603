"""Distillation from the scene-start weights (learning without forgetting, Li and Hoiem 2016).

At each scene start a frozen teacher copy of the learner is taken; every update adds
    L_distill = w * (|D_s - D_t|_1 + |t_s - t_t|_1 + |r_s - r_t|_1),
mean absolute differences between the learner's (student's) and the teacher's scale-0
disparity D, pose translations t and axis-angles r (both pairs of the triplet), on the learner's
whole batch (the online triplet and, for a replaying learner, the replayed ones). No labels are
needed: the teacher's outputs are the targets. The teacher is part of the in-scene checkpoint.
"""

from __future__ import annotations

from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon
from continual_slam.strategies.addons.outputs import FrozenTeacher, distillation_l1
from continual_slam.strategies.base import SceneInfo


@ADDONS.register("distill")
class DistillAddon(StrategyAddon):
    """Distillation (LwF-style) of disparity and pose towards the learner at scene start.
    weight: w."""

    def __init__(self, weight: float = 1.0) -> None:
        if weight < 0:
            raise ValueError(f"weight must be >= 0, got {weight}")
        self.weight = weight
        self.teacher: FrozenTeacher | None = None

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        self.teacher = FrozenTeacher(learner)

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        if self.teacher is None:
            raise RuntimeError("DistillAddon.extra_loss runs inside a scene")
        if self.weight == 0:
            return prediction.terms.total.new_zeros(())
        return self.weight * distillation_l1(prediction, self.teacher.outputs(batch))

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        self.teacher = None

    def scene_state_dict(self) -> dict:
        return {"teacher": None if self.teacher is None else self.teacher.state_dict()}

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        weights = state["teacher"]
        self.teacher = None if weights is None else FrozenTeacher(learner, weights)
