"""One self-supervised forward pass over a triplet: depth of t-1, poses of both pairs, loss."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.geometry import invert_transform
from continual_slam.losses import LossTerms, SelfSupervisedLoss
from continual_slam.networks import DepthNet, DepthOutput, PoseNet, PoseOutput


@dataclass
class TripletFeatures:
    """Weight-independent inputs of `forward_triplet`, computed once and reused across cycles.

    None means "compute it in the forward pass" (e.g. an encoder that adapts).
    depth: the depth encoder's five maps of the target, each (B, C_s, H_s, W_s), finest first;
    pose_earlier_target, pose_target_later: the pose encoder's coarsest map (B, 512, h, w) of
    the pairs (t-2, t-1) and (t-1, t), the only one its decoder reads;
    identity_errors: (B, 2, H, W) `identity_reprojection_errors` of the sources (earlier, later).
    """

    depth: list[Tensor] | None = None
    pose_earlier_target: Tensor | None = None
    pose_target_later: Tensor | None = None
    identity_errors: Tensor | None = None


@dataclass
class TripletPrediction:
    """Network outputs for a triplet (t-2, t-1, t) and the loss they give.

    pose_earlier_target: PoseNet(t-2, t-1), whose T_later_earlier is T_{t-1 <- t-2};
    pose_target_later: PoseNet(t-1, t), whose T_later_earlier is T_{t <- t-1}.
    """

    depth: DepthOutput
    pose_earlier_target: PoseOutput
    pose_target_later: PoseOutput
    terms: LossTerms

    @property
    def T_prev_cur(self) -> Tensor:
        """(B, 4, 4) pose of camera t in camera t-1's frame: the odometry step for frame t."""
        return invert_transform(self.pose_target_later.T_later_earlier)


def forward_triplet(
    depth_net: DepthNet,
    pose_net: PoseNet,
    loss: SelfSupervisedLoss,
    triplet: Triplet,
    generator: torch.Generator | None = None,
    features: TripletFeatures | None = None,
    network_input: Triplet | None = None,
    autocast_dtype: torch.dtype | None = None,
) -> TripletPrediction:
    """Predict depth D(t-1) and the poses O(t-2 -> t-1), O(t-1 -> t), and compute the loss.

    The sources are warped into the target t-1, so the loss needs T_source_target:
    T_{t-2 <- t-1} is the inverse of PoseNet(t-2, t-1) and T_{t <- t-1} is PoseNet(t-1, t).
    `features` supplies precomputed parts (see `continual_slam.adaptation.fast_path`); the result is
    the same as without them. `network_input`: the images the networks see when they differ
    from the ones the loss compares (training augmentation's colour jitter,
    `continual_slam.data.augmentation`); its geometry (size, K) must be the triplet's.
    `autocast_dtype` (e.g. torch.bfloat16): the networks run under torch.autocast with it; their
    outputs, the geometry and the loss stay float32.
    """
    features = TripletFeatures() if features is None else features
    seen = triplet if network_input is None else network_input
    autocast = (
        contextlib.nullcontext()
        if autocast_dtype is None
        else torch.autocast(triplet.target.device.type, dtype=autocast_dtype)
    )
    with autocast:
        if features.depth is None:
            depth = depth_net(seen.target)
        else:
            depth = depth_net.decode(
                features.depth, (triplet.target.shape[-2], triplet.target.shape[-1])
            )
        if features.pose_earlier_target is None:
            pose_earlier_target = pose_net(seen.earlier, seen.target)
        else:
            pose_earlier_target = pose_net.decode([features.pose_earlier_target])
        if features.pose_target_later is None:
            pose_target_later = pose_net(seen.target, seen.later)
        else:
            pose_target_later = pose_net.decode([features.pose_target_later])
    terms = loss(
        target=triplet.target,
        sources=[triplet.earlier, triplet.later],
        T_source_target=[
            invert_transform(pose_earlier_target.T_later_earlier),
            pose_target_later.T_later_earlier,
        ],
        disparities=depth.disparities,
        K=triplet.K,
        distances_m=triplet.distances_m,
        translations=torch.stack(
            [pose_earlier_target.translation, pose_target_later.translation], dim=1
        ),
        valid_mask=triplet.valid_mask,
        identity_errors=features.identity_errors,
        generator=generator,
    )
    return TripletPrediction(depth, pose_earlier_target, pose_target_later, terms)
