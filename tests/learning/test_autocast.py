"""Online autocast: the networks in bfloat16; outputs, geometry and loss stay float32."""

import pytest
import torch
from tests.data.test_augmentation import random_triplet
from tests.testing.engine import make_strategy, parameters_of, run_scene, tiny_scene

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet


def _forward(depth_net, pose_net, triplet, dtype):
    return forward_triplet(
        depth_net,
        pose_net,
        SelfSupervisedLoss(),
        triplet,
        torch.Generator().manual_seed(0),
        autocast_dtype=dtype,
    )


def test_bfloat16_networks_give_float32_outputs_close_to_the_float32_pass():
    torch.manual_seed(0)
    depth_net, pose_net = DepthNet().eval(), PoseNet().eval()
    triplet = random_triplet(batch_size=1, height=32, width=64)
    exact = _forward(depth_net, pose_net, triplet, None)
    low = _forward(depth_net, pose_net, triplet, torch.bfloat16)
    outputs = [*low.depth.disparities, low.depth.depth, low.T_prev_cur, low.terms.total]
    assert all(tensor.dtype == torch.float32 for tensor in outputs)
    # bfloat16 keeps 8 bits of mantissa: agreement to a few per cent, not bit for bit
    torch.testing.assert_close(
        low.depth.disparities[0], exact.depth.disparities[0], rtol=0.05, atol=1e-3
    )
    torch.testing.assert_close(low.terms.total, exact.terms.total, rtol=0.05, atol=0.0)
    assert not torch.equal(
        low.depth.disparities[0], exact.depth.disparities[0]
    )  # it did run in bf16
    low.terms.total.backward()
    gradients = [p.grad for p in depth_net.decoder.parameters() if p.grad is not None]
    assert gradients and all(
        g.dtype == torch.float32 and torch.isfinite(g).all() for g in gradients
    )


def test_an_online_scene_adapts_under_autocast_and_refuses_unknown_precisions():
    strategy = make_strategy("expert")
    before = parameters_of(strategy.odometry_learner())
    options = AdaptationOptions(update_cycles=1, min_distance_m=0.0, autocast="bfloat16")
    module = run_scene(strategy, tiny_scene(num_frames=4), options=options)
    after = parameters_of(strategy.odometry_learner())
    assert any(not torch.equal(before[k], after[k]) for k in before)
    assert all(torch.isfinite(v).all() for v in after.values())
    _, poses = module.slam.trajectory()
    assert torch.isfinite(torch.as_tensor(poses)).all()
    with pytest.raises(ValueError, match="adaptation.autocast must be one of"):
        AdaptationOptions(autocast="int8")
