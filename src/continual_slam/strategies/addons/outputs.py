"""The network outputs that output-based add-ons (MAS, distillation, DER) compare, and the
frozen teacher that distillation compares them with."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction, clone_networks
from continual_slam.networks import DepthOutput, PoseOutput, is_frozen

NetworkOutputs = tuple[Tensor, Tensor, Tensor]


def network_outputs(
    depth: DepthOutput, pose_earlier_target: PoseOutput, pose_target_later: PoseOutput
) -> NetworkOutputs:
    """(B, 1, H, W) scale-0 disparity of the target frame, (B, 2, 3) translations and (B, 2, 3)
    axis-angles of the triplet's two poses (t-2 -> t-1, t-1 -> t)."""
    return (
        depth.disparities[0],
        torch.stack([pose_earlier_target.translation, pose_target_later.translation], dim=1),
        torch.stack([pose_earlier_target.axis_angle, pose_target_later.axis_angle], dim=1),
    )


def learner_outputs(learner: Learner | FrozenTeacher, batch: Triplet) -> NetworkOutputs:
    """The `network_outputs` of a learner's (or a teacher's) depth_net and pose_net on a batch
    (with gradients unless disabled)."""
    return network_outputs(
        learner.depth_net(batch.target),
        learner.pose_net(batch.earlier, batch.target),
        learner.pose_net(batch.target, batch.later),
    )


def distillation_l1(prediction: TripletPrediction, teacher: NetworkOutputs) -> Tensor:
    """|D_s - D_t|_1 + |t_s - t_t|_1 + |r_s - r_t|_1: mean absolute differences of the
    prediction's `network_outputs` from the teacher's."""
    student = network_outputs(
        prediction.depth, prediction.pose_earlier_target, prediction.pose_target_later
    )
    return torch.stack([F.l1_loss(s, t) for s, t in zip(student, teacher, strict=True)]).sum()


class FrozenTeacher(nn.Module):
    """A frozen copy of a learner's networks (its weights now, or `weights`: a state_dict of a
    FrozenTeacher) and its outputs on a batch. A frame's update cycles share one batch object and
    the teacher never changes, so `outputs` runs the teacher once per frame (holding the batch
    keeps the identity check sound)."""

    def __init__(self, learner: Learner, weights: dict | None = None) -> None:
        super().__init__()
        # A deep copy lands on the learner's device (the run has moved it there by now); the
        # learner's frozen encoders are the teacher's too.
        frozen = is_frozen(learner.depth_net.encoder) and is_frozen(learner.pose_net.encoder)
        self.depth_net, self.pose_net = clone_networks(
            learner.depth_net, learner.pose_net, share_encoders=frozen
        )
        if weights is not None:
            self.load_state_dict(weights, strict=True)
        self.eval().requires_grad_(False)
        self._cached: tuple[Triplet, NetworkOutputs] | None = None

    def outputs(self, batch: Triplet) -> NetworkOutputs:
        if self._cached is None or self._cached[0] is not batch:
            with torch.no_grad():
                self._cached = (batch, learner_outputs(self, batch))
        return self._cached[1]
