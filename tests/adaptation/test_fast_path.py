"""The fast online step (`continual_slam.adaptation.fast_path`) gives the naive step's results."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from scripts.benchmarking import (
    MemoryLogger,
    benchmark,
    compose_benchmark_config,
    parse_fast_path,
)
from tests.testing.configs import CONF_DIR
from tests.testing.engine import STRATEGY_ARGUMENTS, run_scene, seeded_networks

from continual_slam.adaptation.fast_path import FastPathOptions, FrozenFeatureCache
from continual_slam.adaptation.options import AsynchronousOptions
from continual_slam.buffers import ReplaySample, UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets
from continual_slam.learning import clone_networks
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import ResNetEncoder
from continual_slam.registry import STRATEGIES
from continual_slam.strategies import DualNetworkStrategy

# one pytest-xdist worker runs the module, so the option cases share each strategy's naive run
pytestmark = pytest.mark.xdist_group("test_fast_path")

# two cycles and three triplets per scene: every reuse shows (within a frame, across triplets)
HEIGHT, WIDTH, CYCLES, FRAMES = 32, 64, 2, 5
REPLAY_ENVIRONMENTS = 2
TOLERANCE = 1e-5
LR = 1e-4
# channels_last and split_replay sum in another order (the convolutions' memory layout; the
# online sample's batch apart from the replayed ones); over the 24 Adam steps of two scenes the
# rounding grows to about a learning rate on the weights, as a sign flip of a near-zero gradient
# moves a weight by up to 2 LR. Measured: channels_last weights 3.6e-4, losses 9.6e-5, poses
# 2.5e-6; split_replay (dual) weights 6.4e-5, losses 9.3e-6, poses 2.1e-9 with the velocity
# loss averaged over the sources (1.4e-6, 3e-8, 9e-9 with the sum: which gradients sit near
# zero is chaotic).
REORDERED_SUM_TOLERANCE = 10 * LR


def _scene(seed: int, environment: str = "toy", num_frames: int = FRAMES) -> ToyScene:
    return ToyScene(num_frames, HEIGHT, WIDTH, seed=seed, environment=environment)


def _strategy(name_or_cls, freeze_encoders: bool = True):
    cls = STRATEGIES.get(name_or_cls) if isinstance(name_or_cls, str) else name_or_cls
    buffer = UnboundedBuffer(seed=0) if cls.uses_replay else None
    extra = STRATEGY_ARGUMENTS.get(name_or_cls, {}) if isinstance(name_or_cls, str) else {}
    depth_net, pose_net = seeded_networks(0)
    strategy = cls(
        depth_net=depth_net,
        pose_net=pose_net,
        optimizer=functools.partial(torch.optim.Adam, lr=LR),
        buffer=buffer,
        freeze_encoders=freeze_encoders,
        **extra,
    )
    for e in range(REPLAY_ENVIRONMENTS if buffer is not None else 0):
        for triplet in SceneTriplets([_scene(100 + e, f"replay_{e}", num_frames=4)]):
            buffer.add(ReplaySample.from_triplet(triplet, f"replay_{e}"))
    return strategy


class _EncoderCalls:
    """Counts the images each ResNetEncoder of the strategy encodes, by learner and network."""

    def __init__(self, strategy) -> None:
        self.images: dict[str, int] = {}
        for learner_name, learner in strategy.learners.items():
            for net in ("depth_net", "pose_net"):
                key = f"{learner_name}.{net}"
                self.images[key] = 0
                encoder = getattr(learner, net).encoder
                encoder.register_forward_hook(functools.partial(self._count, key))

    def _count(self, key, module, inputs, output) -> None:
        self.images[key] += inputs[0].shape[0]


def _deploy(strategy, fast_path, scenes=(1, 2), observers=()):
    """Run the strategy over the scenes; per adapted frame the odometry steps (N, 4, 4) and the
    logged losses (N, L), both over all scenes."""
    steps, losses = [], []
    for index, seed in enumerate(scenes):
        scene = _scene(seed)
        logger = MemoryLogger()
        module = run_scene(
            strategy,
            scene,
            index=index,
            update_cycles=CYCLES,
            seed=index,
            fast_path=fast_path,
            loggers=[logger],
            observers=observers,
        )
        _, T_world_cam = module.slam.odometry_trajectory()
        steps.append(np.linalg.inv(T_world_cam[:-1]) @ T_world_cam[1:])
        for _, metrics in logger.history:
            keys = sorted(
                k
                for k in metrics
                if k.endswith(("/loss_first_cycle", "/loss_last_cycle", "/photometric"))
            )
            if keys:
                losses.append([metrics[k] for k in keys])
    return np.concatenate(steps), np.array(losses)


def _assert_same_results(fast_strategy, fast, naive_strategy, naive, atol=TOLERANCE) -> None:
    (fast_steps, fast_losses), (naive_steps, naive_losses) = fast, naive
    np.testing.assert_allclose(fast_steps, naive_steps, rtol=0, atol=atol)
    assert fast_losses.shape == naive_losses.shape
    np.testing.assert_allclose(fast_losses, naive_losses, rtol=0, atol=atol)
    for name, learner in fast_strategy.learners.items():
        other = naive_strategy.learners[name].state_dict()
        for key, value in learner.state_dict().items():
            torch.testing.assert_close(value, other[key], rtol=0, atol=atol, msg=key)


SPLIT = FastPathOptions(split_replay=True)
CASES = [pytest.param(name, FastPathOptions(), id=name) for name in STRATEGIES.names()] + [
    pytest.param("dual", SPLIT, id="dual-split_replay"),
    pytest.param("general", SPLIT, id="general-split_replay"),
    pytest.param("dual", FastPathOptions(channels_last=True), id="dual-channels_last"),
]


@functools.cache
def _naive_run(name: str):
    """The naive step's strategy and results over the two scenes, once per strategy and worker
    (several option cases compare with it; read only)."""
    strategy = _strategy(name)
    return strategy, _deploy(strategy, False)


@pytest.mark.parametrize(("name", "options"), CASES)
def test_fast_and_naive_paths_give_the_same_poses_losses_and_weights(name, options):
    # Two scenes: the second starts from the first's weights (dual: the expert takes the
    # generalizer's, EWC's penalty is active), and the cache must start afresh. The default
    # options reuse only what the naive step computes in the same call: bit-identical results.
    fast_strategy = _strategy(name)
    fast = _deploy(fast_strategy, options)
    naive_strategy, naive = _naive_run(name)
    if fast_strategy.updating_learners():
        assert len(fast[1]) == 2 * (FRAMES - 2)  # every frame from the third adapts
    atol = 0.0 if options == FastPathOptions() else TOLERANCE
    if options.channels_last or options.split_replay:
        atol = REORDERED_SUM_TOLERANCE
    _assert_same_results(fast_strategy, fast, naive_strategy, naive, atol)


class _OwnEncodersDual(DualNetworkStrategy):
    """The dual network with the expert's own copies of the frozen encoders (as a strategy whose
    learners load their networks separately has): the cache finds them identical by weight."""

    def build_learners(self, depth_net, pose_net):
        expert_depth, expert_pose = clone_networks(depth_net, pose_net)
        return {
            "generalizer": self.make_learner("generalizer", depth_net, pose_net),
            "expert": self.make_learner("expert", expert_depth, expert_pose),
        }


def test_dual_encodes_each_batch_once_per_frame_and_the_experts_pairs_once():
    strategy = _strategy(_OwnEncodersDual)
    calls = _EncoderCalls(strategy)
    _deploy(strategy, True, scenes=(1,))
    adapted = FRAMES - 2
    # The generalizer's replay-mixed batch is encoded whole once per frame; the expert encodes
    # its target once per frame, pair (0, 1) for the scene's second frame (no triplet yet),
    # both pairs of the first triplet and then only the new pair (t-1, t) per frame.
    assert calls.images == {
        "generalizer.depth_net": adapted * (1 + REPLAY_ENVIRONMENTS),
        "generalizer.pose_net": adapted * 2 * (1 + REPLAY_ENVIRONMENTS),
        "expert.depth_net": adapted,
        "expert.pose_net": 1 + 2 + (adapted - 1),
    }
    naive_strategy = _strategy(_OwnEncodersDual)
    naive_calls = _EncoderCalls(naive_strategy)
    _deploy(naive_strategy, False, scenes=(1,))
    assert naive_calls.images["expert.depth_net"] == adapted * CYCLES
    # The dual network itself shares the frozen encoder modules (both hooks count every call
    # of one module): the same passes in all.
    shared = _strategy("dual")
    shared_calls = _EncoderCalls(shared)
    _deploy(shared, True, scenes=(1,))
    for net in ("depth_net", "pose_net"):
        total = calls.images[f"generalizer.{net}"] + calls.images[f"expert.{net}"]
        assert shared_calls.images[f"generalizer.{net}"] == total
        assert shared_calls.images[f"expert.{net}"] == total


def test_split_replay_encodes_each_online_image_once_for_both_learners():
    strategy = _strategy(_OwnEncodersDual)
    calls = _EncoderCalls(strategy)
    _deploy(strategy, SPLIT, scenes=(1,))
    adapted = FRAMES - 2
    # Generalizer first: the online target and pair (t-1, t) once per frame (both pairs on the
    # first triplet) and the replay samples; the expert reuses all of it and encodes only
    # pair (0, 1) for the scene's second frame.
    assert calls.images == {
        "generalizer.depth_net": adapted * (1 + REPLAY_ENVIRONMENTS),
        "generalizer.pose_net": adapted + 1 + adapted * 2 * REPLAY_ENVIRONMENTS,
        "expert.depth_net": 0,
        "expert.pose_net": 1,
    }


class _DivergedDual(_OwnEncodersDual):
    """The expert's depth encoder differs from the generalizer's after the scene start."""

    def on_scene_start(self, scene) -> None:
        super().on_scene_start(scene)
        with torch.no_grad():
            self.learners["expert"].depth_net.encoder.resnet.conv1.weight.mul_(1.05)


def test_learners_with_different_encoders_do_not_share_features():
    fast_strategy = _strategy(_DivergedDual)
    calls = _EncoderCalls(fast_strategy)
    fast = _deploy(fast_strategy, SPLIT, scenes=(1,))
    assert calls.images["expert.depth_net"] == FRAMES - 2  # its own, once per frame
    assert calls.images["expert.pose_net"] == 1  # the pose encoders are still identical
    naive_strategy = _strategy(_DivergedDual)
    naive = _deploy(naive_strategy, False, scenes=(1,))
    _assert_same_results(fast_strategy, fast, naive_strategy, naive)


def _change_encoder_mid_scene(adaptation, outcome) -> None:
    """Writes into the expert's pose encoder in place after the third frame, when the cache
    holds pose features of pair (1, 2) computed with the old weights (by the expert itself, or
    with split_replay by the generalizer for both)."""
    if outcome.frame_index == 2:
        with torch.no_grad():
            expert = adaptation.strategy.learners["expert"]
            expert.pose_net.encoder.resnet.conv1.weight.mul_(1.05)


@pytest.mark.parametrize("options", [FastPathOptions(), SPLIT], ids=["default", "split_replay"])
def test_weights_written_mid_scene_invalidate_cached_features(options):
    fast_strategy, naive_strategy = _strategy(_OwnEncodersDual), _strategy(_OwnEncodersDual)
    fast = _deploy(fast_strategy, options, scenes=(1,), observers=[_change_encoder_mid_scene])
    naive = _deploy(naive_strategy, False, scenes=(1,), observers=[_change_encoder_mid_scene])
    _assert_same_results(fast_strategy, fast, naive_strategy, naive)


def test_unfrozen_encoders_are_recomputed_every_cycle_and_match_the_naive_path():
    fast_strategy = _strategy("general", freeze_encoders=False)
    naive_strategy = _strategy("general", freeze_encoders=False)
    learner = fast_strategy.learners["network"]
    encoder_before = {k: v.clone() for k, v in learner.depth_net.encoder.state_dict().items()}
    calls = _EncoderCalls(fast_strategy)
    fast = _deploy(fast_strategy, True, scenes=(1,))
    naive = _deploy(naive_strategy, False, scenes=(1,))
    adapted = FRAMES - 2
    assert calls.images["network.depth_net"] == adapted * CYCLES * (1 + REPLAY_ENVIRONMENTS)
    encoder_after = learner.depth_net.encoder.state_dict()
    assert any(not torch.equal(v, encoder_after[k]) for k, v in encoder_before.items())
    _assert_same_results(fast_strategy, fast, naive_strategy, naive)


def test_cache_gives_nothing_for_unfrozen_encoders_but_the_identity_errors():
    strategy = _strategy("expert", freeze_encoders=False)
    learner = strategy.learners["network"]
    online = SceneTriplets([_scene(1, num_frames=3)])[0]
    cache = FrozenFeatureCache(SelfSupervisedLoss(), FastPathOptions())
    cache.start_frame((0, 1, 2), [learner])
    features = cache.features(learner, online, online, (0, 1, 2))
    assert features.depth is None and features.pose_earlier_target is None
    assert features.pose_target_later is None
    assert features.identity_errors.shape == (1, 2, HEIGHT, WIDTH)


def test_regrouping_follows_in_place_weight_changes():
    cache = FrozenFeatureCache(SelfSupervisedLoss(), FastPathOptions())
    torch.manual_seed(0)
    a = ResNetEncoder().eval().requires_grad_(False)
    b = ResNetEncoder().eval().requires_grad_(False)
    b.load_state_dict(a.state_dict())
    assert cache._groups_current([a, b]) is False
    cache._regroup([a, b])
    assert cache._group_of(a) == cache._group_of(b) and cache._groups_current([a, b])
    with torch.no_grad():
        b.resnet.bn1.running_mean.add_(1.0)
    assert not cache._groups_current([a, b])
    cache._regroup([a, b])
    assert cache._group_of(a) != cache._group_of(b)


def test_options_need_encoder_features_for_the_reuses_built_on_them():
    with pytest.raises(ValueError, match="need encoder_features"):
        FastPathOptions(encoder_features=False, across_triplets=True)
    assert not FastPathOptions.naive().caches and FastPathOptions().caches
    only_identity = FastPathOptions(
        encoder_features=False, across_triplets=False, share_between_learners=False
    )
    assert parse_fast_path("identity_errors") == only_identity
    with pytest.raises(ValueError, match="unknown fast-path options"):
        parse_fast_path("encoder_features,channels")


def test_benchmark_report_compares_with_the_naive_path():
    cfg = compose_benchmark_config(CONF_DIR, "dual", HEIGHT, WIDTH, cycles=2)
    report = benchmark(
        cfg, frames=2, warmup=1, replay=1, fast_path=FastPathOptions(), compare_naive=True
    )
    assert report["timed_frames"] == report["naive"]["timed_frames"] == 2
    assert report["replay_environments"] == 1
    assert 0 < report["min"] <= report["seconds_per_frame"] <= report["max"]
    assert report["peak_rss_mb"] > 0 and report["speedup_vs_naive"] > 0
    assert report["max_abs_pose_diff"] <= TOLERANCE and report["max_abs_loss_diff"] <= TOLERANCE
    # (1 warm-up + 2 timed frames) x 2 learners x first / last cycle
    assert report["losses_compared"] == 3 * 2 * 2
    assert report["update_steps_mean"] == 2.0  # fixed c: every learner takes its two steps


def test_benchmark_reports_the_asynchronous_mode():
    cfg = compose_benchmark_config(CONF_DIR, "expert", HEIGHT, WIDTH, cycles=2)
    report = benchmark(
        cfg,
        frames=4,
        warmup=1,
        replay=0,
        fast_path=FastPathOptions(),
        asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=2, realtime=False),
    )
    summary = report["asynchronous"]
    assert summary["asynchronous"] is True and 1 <= summary["pose_lag_frames_max"] <= 2
    assert summary["frames_adapted"] + summary["frames_not_adapted"] == 5
    assert report["timed_frames"] == 4
