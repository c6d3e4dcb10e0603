"""Distillation from the scene-start weights (learning without forgetting, Li and Hoiem 2016).

At each scene start a frozen teacher copy of the learner is taken; every update adds
    L_distill = w * (|D_s - D_t|_1 + |t_s - t_t|_1 + |r_s - r_t|_1),
mean absolute differences between the learner's (student's) and the teacher's scale-0
disparity D, pose translations t and axis-angles r (both pairs of the triplet), on the learner's
whole batch (the online triplet and, for a replaying learner, the replayed ones). No labels are
needed: the teacher's outputs are the targets. The teacher is part of the in-scene checkpoint.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction, clone_networks
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon
from continual_slam.strategies.addons.outputs import NetworkOutputs, network_outputs
from continual_slam.strategies.base import SceneInfo


@ADDONS.register("distill")
class DistillAddon(StrategyAddon):
    """Distillation (LwF-style) of disparity and pose towards the learner at scene start.
    weight: w."""

    def __init__(self, weight: float = 1.0) -> None:
        if weight < 0:
            raise ValueError(f"weight must be >= 0, got {weight}")
        self.weight = weight
        self.teacher: nn.ModuleDict | None = None
        self._cached: tuple[Triplet, NetworkOutputs] | None = None

    def on_scene_start(self, learner: Learner, scene: SceneInfo) -> None:
        self._set_teacher(learner, None)

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        if self.teacher is None:
            raise RuntimeError("DistillAddon.extra_loss runs inside a scene")
        if self.weight == 0:
            return prediction.terms.total.new_zeros(())
        student = network_outputs(
            prediction.depth, prediction.pose_earlier_target, prediction.pose_target_later
        )
        teacher = self._teacher_outputs(batch)
        terms = torch.stack([F.l1_loss(s, t) for s, t in zip(student, teacher, strict=True)])
        return self.weight * terms.sum()

    def on_scene_end(self, learner: Learner, scene: SceneInfo) -> None:
        self.teacher = None
        self._cached = None

    def scene_state_dict(self) -> dict:
        return {"teacher": None if self.teacher is None else self.teacher.state_dict()}

    def load_scene_state_dict(self, learner: Learner, state: dict) -> None:
        self.teacher = None
        if state["teacher"] is not None:
            self._set_teacher(learner, state["teacher"])

    def _set_teacher(self, learner: Learner, weights: dict | None) -> None:
        # A deep copy lands on the learner's device (the run has moved it there by now).
        depth_net, pose_net = clone_networks(learner.depth_net, learner.pose_net)
        self.teacher = nn.ModuleDict({"depth_net": depth_net, "pose_net": pose_net})
        if weights is not None:
            self.teacher.load_state_dict(weights, strict=True)
        self.teacher.eval().requires_grad_(False)
        self._cached = None

    def _teacher_outputs(self, batch: Triplet) -> NetworkOutputs:
        # A frame's update cycles share one batch object and the teacher is fixed within the
        # scene: one teacher pass per frame (holding the batch keeps the identity check sound).
        if self._cached is None or self._cached[0] is not batch:
            assert self.teacher is not None
            depth_net, pose_net = self.teacher["depth_net"], self.teacher["pose_net"]
            with torch.no_grad():
                outputs = network_outputs(
                    depth_net(batch.target),
                    pose_net(batch.earlier, batch.target),
                    pose_net(batch.target, batch.later),
                )
            self._cached = (batch, outputs)
        return self._cached[1]
