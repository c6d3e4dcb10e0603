"""Learning without forgetting (after Li and Hoiem 2016) by distillation from scene-start weights.

One network adapts on online data only. At each scene start a frozen teacher copy of its weights
is taken, and every update adds
    L_lwf = w * (|D_s - D_t|_1 + |t_s - t_t|_1 + |r_s - r_t|_1),
mean absolute differences between the student's and the teacher's scale-0 disparity D, pose
translations t and axis-angles r (both pairs of the triplet) on the same batch. The teacher is a
function of the weights at scene start, which `state_dict` carries, so it adds no state of its
own: a strategy loaded from a state rebuilds the identical teacher when the next scene starts.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction, clone_networks
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.strategies import ContinualStrategy, SceneInfo
from continual_slam.strategies.addons.outputs import NetworkOutputs, network_outputs
from torch import Tensor, nn


class LwfStrategy(ContinualStrategy):
    """One network, distilled towards a frozen copy of itself taken at scene start."""

    def __init__(self, *args, distillation_weight: float = 1.0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if distillation_weight < 0:
            raise ValueError(f"distillation_weight must be >= 0, got {distillation_weight}")
        self.distillation_weight = distillation_weight
        self.teacher: nn.ModuleDict | None = None
        self._cached: tuple[Triplet, NetworkOutputs] | None = None

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        return {"network": self.make_learner("network", depth_net, pose_net)}

    def odometry_learner(self) -> Learner:
        return self.learners["network"]

    def on_scene_start(self, scene: SceneInfo) -> None:
        super().on_scene_start(scene)
        network = self.learners["network"]
        # A deep copy lands on the network's device (the run has moved it there by now).
        depth_net, pose_net = clone_networks(network.depth_net, network.pose_net)
        self.teacher = nn.ModuleDict({"depth_net": depth_net, "pose_net": pose_net})
        self.teacher.eval().requires_grad_(False)
        self._cached = None

    def scene_state_dict(self) -> dict:
        return {**super().scene_state_dict(), "teacher": self.teacher.state_dict()}

    def load_scene_state_dict(self, state: dict) -> None:
        super().load_scene_state_dict(state)
        network = self.learners["network"]
        depth_net, pose_net = clone_networks(network.depth_net, network.pose_net)
        self.teacher = nn.ModuleDict({"depth_net": depth_net, "pose_net": pose_net})
        self.teacher.load_state_dict(state["teacher"], strict=True)
        self.teacher.eval().requires_grad_(False)
        self._cached = None

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        if self.teacher is None:
            raise RuntimeError("LwfStrategy.extra_loss runs inside a scene (after on_scene_start)")
        if self.distillation_weight == 0:
            return prediction.terms.total.new_zeros(())
        student = network_outputs(
            prediction.depth, prediction.pose_earlier_target, prediction.pose_target_later
        )
        teacher = self._teacher_outputs(batch)
        terms = torch.stack([F.l1_loss(s, t) for s, t in zip(student, teacher, strict=True)])
        return self.distillation_weight * terms.sum()

    def _teacher_outputs(self, batch: Triplet) -> NetworkOutputs:
        # The update cycles of a frame share one batch object and the teacher never changes
        # within a scene, so one teacher pass per frame suffices; holding the batch keeps the
        # identity check sound.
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

    def on_scene_end(self, scene: SceneInfo) -> None:
        self.teacher = None
        self._cached = None
        super().on_scene_end(scene)
