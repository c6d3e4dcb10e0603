"""The networks, the geometry and the loss run in float64 when the networks do (the precision
a library's numerics are checked in); autocast's lower precision alone is cast back."""

from __future__ import annotations

import torch
from tests.testing.engine import tiny_scene

from continual_slam.data.triplets import SceneTriplets
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet


def test_a_float64_forward_and_backward_through_the_loss_stays_float64():
    torch.manual_seed(0)
    depth_net, pose_net = DepthNet().double().eval(), PoseNet().double().eval()
    loss = SelfSupervisedLoss().double()
    triplet = SceneTriplets([tiny_scene(seed=3, num_frames=3)])[0].with_dtype(torch.float64)
    prediction = forward_triplet(
        depth_net, pose_net, loss, triplet, generator=torch.Generator().manual_seed(0)
    )
    assert prediction.depth.depth.dtype == torch.float64
    assert prediction.pose_target_later.T_later_earlier.dtype == torch.float64
    assert prediction.terms.total.dtype == torch.float64
    prediction.terms.total.backward()
    gradients = [p.grad for p in [*depth_net.parameters(), *pose_net.parameters()]]
    assert all(
        g is None or (g.dtype == torch.float64 and torch.isfinite(g).all()) for g in gradients
    )
    assert any(g is not None and g.abs().sum() > 0 for g in gradients)
