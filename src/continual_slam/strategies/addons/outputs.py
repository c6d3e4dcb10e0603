"""The network outputs that output-based add-ons (MAS, distillation) compare."""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner
from continual_slam.networks import DepthOutput, PoseOutput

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


def learner_outputs(learner: Learner, batch: Triplet) -> NetworkOutputs:
    """The learner's `network_outputs` on a batch (with gradients unless disabled)."""
    return network_outputs(
        learner.depth_net(batch.target),
        learner.pose_net(batch.earlier, batch.target),
        learner.pose_net(batch.target, batch.later),
    )
