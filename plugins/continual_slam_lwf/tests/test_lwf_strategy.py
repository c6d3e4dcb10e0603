"""LwfStrategy under the same contract as the built-in strategies, plus its distillation term."""

from __future__ import annotations

import functools

import lightning as L
import pytest
import torch
from continual_slam.adaptation.frames import SceneFrames
from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.adaptation.scene import SceneAdaptation
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets
from continual_slam.learning import forward_triplet
from continual_slam.lit.online import OnlineAdaptationModule
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.slam import OdometryBackend
from continual_slam.strategies import SceneInfo
from torch.utils.data import DataLoader

from continual_slam_lwf import LwfStrategy

# Local twins of the main repository's tests/testing/engine.py: the plugin tests stand alone.


def tiny_scene(seed: int = 0, num_frames: int = 6) -> ToyScene:
    return ToyScene(num_frames=num_frames, height=32, width=64, seed=seed, environment="toy")


def make_strategy(seed: int = 0, distillation_weight: float = 1.0) -> LwfStrategy:
    torch.manual_seed(seed)
    return LwfStrategy(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4),
        distillation_weight=distillation_weight,
    )


def run_scene(strategy, scene, index: int = 0, seed: int = 0) -> SceneAdaptation:
    """Deploy the strategy on one scene under a real Lightning Trainer (2 update cycles)."""
    adaptation = SceneAdaptation(
        strategy,
        SelfSupervisedLoss(),
        OdometryBackend(),
        SceneInfo(name=f"scene_{index:02d}", environment=scene.environment, index=index),
        AdaptationOptions(update_cycles=2),
        seed=seed,
    )
    trainer = L.Trainer(
        accelerator="cpu",
        max_epochs=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    trainer.fit(OnlineAdaptationModule(adaptation), DataLoader(SceneFrames(scene), batch_size=None))
    return adaptation


def parameters_of(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def distillation(strategy: LwfStrategy, triplet) -> float:
    network = strategy.learners["network"]
    prediction = forward_triplet(network.depth_net, network.pose_net, SelfSupervisedLoss(), triplet)
    return float(strategy.extra_loss(network, triplet, prediction).detach())


def test_scene_runs_frozen_encoders_stay_bit_identical_and_decoders_change():
    strategy = make_strategy()
    before = parameters_of(strategy.learners["network"])
    module = run_scene(strategy, tiny_scene())
    indices, poses = module.slam.trajectory()
    assert module.frames_used == len(indices) == 6 and poses.shape == (6, 4, 4)
    assert torch.isfinite(torch.from_numpy(poses)).all()
    after = parameters_of(strategy.learners["network"])
    encoders = [k for k in before if ".encoder." in f".{k}"]
    decoders = [k for k in before if ".decoder." in f".{k}"]
    assert encoders and decoders
    assert all(torch.equal(before[k], after[k]) for k in encoders)
    assert any(not torch.equal(before[k], after[k]) for k in decoders)
    assert strategy.seen_environments == ["toy"]
    assert strategy.teacher is None  # dropped at scene end, retaken at the next start


def test_state_round_trip_reproduces_the_next_scene_exactly():
    first = make_strategy(seed=0)
    run_scene(first, tiny_scene(seed=1), index=0)
    second = make_strategy(seed=99)  # different initial weights, overwritten by the state
    second.load_state_dict(first.state_dict())
    next_scene = tiny_scene(seed=2)
    a = run_scene(first, next_scene, index=1, seed=7)
    b = run_scene(second, next_scene, index=1, seed=7)
    assert torch.equal(
        torch.from_numpy(a.slam.trajectory()[1]), torch.from_numpy(b.slam.trajectory()[1])
    )
    pa, pb = parameters_of(first.learners["network"]), parameters_of(second.learners["network"])
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_distillation_is_zero_at_scene_start_and_positive_once_the_student_moved():
    strategy = make_strategy()
    triplets = SceneTriplets([tiny_scene(seed=3)])
    strategy.on_scene_start(SceneInfo("s", "toy", 0))
    assert distillation(strategy, triplets[0]) == 0.0
    assert distillation(strategy, triplets[1]) == 0.0
    assert not any(p.requires_grad for p in strategy.teacher.parameters())
    decoders = [
        p for n, p in strategy.learners["network"].named_parameters() if ".decoder." in f".{n}"
    ]
    with torch.no_grad():
        for parameter in decoders:
            parameter.add_(0.01)
    assert distillation(strategy, triplets[0]) > 0.0
    strategy.on_scene_start(SceneInfo("next", "toy", 1))  # the moved weights become the teacher
    assert distillation(strategy, triplets[0]) == 0.0


def test_distillation_gradient_reaches_the_student_only():
    strategy = make_strategy(distillation_weight=2.0)
    triplet = SceneTriplets([tiny_scene(seed=4)])[0]
    strategy.on_scene_start(SceneInfo("s", "toy", 0))
    network = strategy.learners["network"]
    with torch.no_grad():
        for name, parameter in network.named_parameters():
            if ".decoder." in f".{name}":
                parameter.add_(0.01)
    prediction = forward_triplet(network.depth_net, network.pose_net, SelfSupervisedLoss(), triplet)
    strategy.extra_loss(network, triplet, prediction).backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in network.parameters())
    assert all(p.grad is None for p in strategy.teacher.parameters())


def test_invalid_weight_and_use_outside_a_scene_are_refused():
    with pytest.raises(ValueError, match="distillation_weight"):
        make_strategy(distillation_weight=-1.0)
    strategy = make_strategy()
    triplet = SceneTriplets([tiny_scene(seed=5)])[0]
    with pytest.raises(RuntimeError, match="inside a scene"):
        distillation(strategy, triplet)
