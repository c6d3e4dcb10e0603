"""Gradient flow through both networks and freezing of the encoders."""

import pytest
import torch

from continual_slam.networks import DepthNet, PoseNet, set_requires_grad


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def _loss(depth_net, pose_net):
    earlier, later = torch.rand(1, 3, 32, 96), torch.rand(1, 3, 32, 96)
    depth = depth_net(later)
    pose = pose_net(earlier, later)
    return sum(d.mean() for d in depth.disparities) + pose.T_later_earlier[:, :3, :].sum()


def test_gradients_reach_every_parameter():
    depth_net, pose_net = DepthNet(), PoseNet()
    _loss(depth_net, pose_net).backward()
    for net in (depth_net, pose_net):
        for name, parameter in net.named_parameters():
            assert parameter.grad is not None, name
        assert any(p.grad.abs().sum() > 0 for p in net.decoder.parameters())


def test_frozen_encoders_get_no_gradient():
    depth_net, pose_net = DepthNet(), PoseNet()
    for net in (depth_net, pose_net):
        set_requires_grad(net.encoder, False)
    _loss(depth_net, pose_net).backward()
    for net in (depth_net, pose_net):
        assert all(p.grad is None for p in net.encoder.parameters())
        assert all(p.grad is not None for p in net.decoder.parameters())


def test_frozen_batch_norm_keeps_running_statistics():
    depth_net = DepthNet().train()
    set_requires_grad(depth_net.encoder, False)
    before = depth_net.encoder.resnet.bn1.running_mean.clone()
    depth_net(torch.rand(2, 3, 32, 96))
    assert not depth_net.encoder.training and depth_net.decoder.training
    assert torch.equal(depth_net.encoder.resnet.bn1.running_mean, before)


def test_unfreeze_restores_training():
    pose_net = PoseNet()
    set_requires_grad(pose_net.encoder, False)
    set_requires_grad(pose_net.encoder, True)
    assert pose_net.encoder.training
    assert all(p.requires_grad for p in pose_net.encoder.parameters())
