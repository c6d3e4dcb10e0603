"""Contract tests over every registered strategy: a few online steps on a tiny stream."""

from __future__ import annotations

import pytest
import torch
from tests.testing.engine import (
    make_strategy,
    parameters_of,
    run_scene,
    seeded_networks,
    tiny_scene,
)

from continual_slam.buffers import ReplaySample, UnboundedBuffer
from continual_slam.data.triplets import SceneTriplets
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.run_state import StreamProgress, load_run_state, save_run_state
from continual_slam.strategies import SceneInfo
from continual_slam.strategies.addons.outputs import FrozenTeacher

STRATEGY_NAMES = STRATEGIES.names()


def _seed_buffer(strategy, environment: str, seed: int, count: int = 2) -> None:
    triplets = SceneTriplets([tiny_scene(seed=seed, environment=environment, num_frames=count + 2)])
    for i in range(count):
        strategy.buffer.add(ReplaySample.from_triplet(triplets[i], environment))


def test_the_tests_cached_networks_are_those_a_seeded_build_gives():
    for _ in range(2):  # the first call builds, the second copies
        depth_net, pose_net = seeded_networks(3)
        after_cached = torch.rand(3)
        torch.manual_seed(3)
        built = (DepthNet(), PoseNet())
        assert torch.equal(after_cached, torch.rand(3))  # the global generator as left by building
        for cached, fresh in zip((depth_net, pose_net), built, strict=True):
            expected = fresh.state_dict()
            assert all(torch.equal(v, expected[k]) for k, v in cached.state_dict().items())
    assert seeded_networks(3)[0] is not depth_net  # a copy each time


@pytest.mark.parametrize("name", STRATEGY_NAMES)
def test_scene_runs_and_frozen_parameters_stay_bit_identical(name):
    strategy = make_strategy(name)
    before = {n: parameters_of(l) for n, l in strategy.learners.items()}
    module = run_scene(strategy, tiny_scene())
    indices, poses = module.slam.trajectory()
    assert module.frames_used == len(indices) == 6 and poses.shape == (6, 4, 4)
    assert torch.isfinite(torch.from_numpy(poses)).all()
    for learner_name, learner in strategy.learners.items():
        after = parameters_of(learner)
        for key, value in before[learner_name].items():
            if ".encoder." in f".{key}":
                assert torch.equal(value, after[key]), f"{name}: frozen {key} changed"
        changed = any(not torch.equal(v, after[k]) for k, v in before[learner_name].items())
        adapts = learner.optimizer is not None
        assert changed == adapts, f"{name}/{learner_name}: adapts={adapts} but changed={changed}"
    assert strategy.seen_environments == ["toy"]


def test_fixed_changes_nothing_and_uses_no_buffer():
    strategy = make_strategy("fixed")
    assert strategy.buffer is None and not strategy.updating_learners()


def test_dual_generalizer_batch_has_one_sample_per_earlier_environment_and_none_of_current():
    strategy = make_strategy("dual")
    _seed_buffer(strategy, "env_a", seed=10)
    _seed_buffer(strategy, "env_b", seed=20)
    _seed_buffer(strategy, "current", seed=30)
    strategy.on_scene_start(SceneInfo("s", "current", 0))
    online = SceneTriplets([tiny_scene(seed=40, environment="current")])[0]
    generalizer, expert = strategy.learners["generalizer"], strategy.learners["expert"]
    batch = strategy.prepare_batch(generalizer, online, online)
    assert batch.batch_size == 3
    assert torch.equal(batch.target[0], online.target[0])
    stored = {
        env: [
            strategy.buffer.storage.get(e.key).to_triplet().target[0]
            for e in strategy.buffer.entries
            if e.environment == env
        ]
        for env in ("env_a", "env_b", "current")
    }
    replayed = batch.target[1:]
    for env, expected_count in (("env_a", 1), ("env_b", 1), ("current", 0)):
        hits = sum(any(torch.equal(r, s) for s in stored[env]) for r in replayed)
        assert hits == expected_count, env
    assert strategy.prepare_batch(expert, online, online) is online


def test_dual_expert_and_generalizer_diverge_and_expert_restarts_from_generalizer():
    strategy = make_strategy("dual")
    _seed_buffer(strategy, "other", seed=5)
    run_scene(strategy, tiny_scene(seed=1))
    expert = parameters_of(strategy.learners["expert"])
    generalizer = parameters_of(strategy.learners["generalizer"])
    assert any(not torch.equal(expert[k], generalizer[k]) for k in expert)
    strategy.on_scene_start(SceneInfo("next", "toy", 1))
    restarted = parameters_of(strategy.learners["expert"])
    assert all(torch.equal(restarted[k], generalizer[k]) for k in restarted)
    assert not strategy.learners["expert"].optimizer.state


@pytest.mark.parametrize("freeze_encoders", [True, False])
def test_dual_learners_share_their_encoders_exactly_when_they_are_frozen(tmp_path, freeze_encoders):
    torch.manual_seed(0)
    strategy = STRATEGIES.get("dual")(
        DepthNet(),
        PoseNet(),
        optimizer=torch.optim.Adam,
        buffer=UnboundedBuffer(seed=0),
        freeze_encoders=freeze_encoders,
    )
    generalizer, expert = strategy.learners["generalizer"], strategy.learners["expert"]
    for network in ("depth_net", "pose_net"):
        shared = getattr(expert, network).encoder is getattr(generalizer, network).encoder
        assert shared == freeze_encoders
        assert getattr(expert, network).decoder is not getattr(generalizer, network).decoder
    teacher = FrozenTeacher(generalizer)  # a distillation teacher shares them the same way
    assert (teacher.pose_net.encoder is generalizer.pose_net.encoder) == freeze_encoders
    assert teacher.depth_net.decoder is not generalizer.depth_net.decoder
    # a saved state holds shared encoders once: the loaded tensors share one storage again
    save_run_state(tmp_path, strategy.state_dict(), StreamProgress())
    learners = load_run_state(tmp_path)[0]["learners"]
    key = "depth_net.encoder.resnet.conv1.weight"
    pointers = {learners[n]["weights"][key].untyped_storage().data_ptr() for n in learners}
    assert len(pointers) == (1 if freeze_encoders else 2)
    # the expert's restart copies the generalizer's weights; a shared encoder onto itself
    expert.copy_weights_from(generalizer)
    copied, source = expert.state_dict(), generalizer.state_dict()
    assert all(torch.equal(copied[k], source[k]) for k in source)


@pytest.mark.parametrize("name", STRATEGY_NAMES)
def test_state_round_trip_reproduces_the_next_scene_exactly(name):
    # one update per adapted frame: what the state holds needs no more
    first = make_strategy(name, seed=0)
    run_scene(first, tiny_scene(seed=1), index=0, update_cycles=1)
    state = first.state_dict()
    second = make_strategy(name, seed=99)  # different initial weights, overwritten by the state
    second.load_state_dict(state)
    next_scene = tiny_scene(seed=2)
    a = run_scene(first, next_scene, index=1, seed=7, update_cycles=1)
    b = run_scene(second, next_scene, index=1, seed=7, update_cycles=1)
    assert torch.equal(
        torch.from_numpy(a.slam.trajectory()[1]), torch.from_numpy(b.slam.trajectory()[1])
    )
    for learner_name in first.learners:
        pa, pb = (
            parameters_of(first.learners[learner_name]),
            parameters_of(second.learners[learner_name]),
        )
        assert all(torch.equal(pa[k], pb[k]) for k in pa), learner_name


def test_state_from_another_strategy_is_refused():
    state = make_strategy("expert").state_dict()
    with pytest.raises(ValueError, match="saved by 'ExpertStrategy'"):
        make_strategy("general").load_state_dict(state)


def test_replaying_strategy_without_buffer_is_refused():
    cls = STRATEGIES.get("dual")
    with pytest.raises(ValueError, match="needs a replay buffer"):
        cls(DepthNet(), PoseNet(), optimizer=torch.optim.Adam, buffer=None)
