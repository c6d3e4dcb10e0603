"""Add-ons: the contract every one keeps, and each method on a case with a known answer."""

from __future__ import annotations

import pytest
import torch
from tests.testing.engine import make_strategy, parameters_of, run_scene, tiny_scene
from torch import nn

from continual_slam.buffers import ReplaySample, UnboundedBuffer
from continual_slam.data.triplets import SceneTriplets
from continual_slam.data.types import collate_triplets
from continual_slam.learning import Learner, forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import ADDONS
from continual_slam.strategies import SceneInfo
from continual_slam.strategies.addons import (
    AGemAddon,
    DerAddon,
    DistillAddon,
    MasAddon,
    SiAddon,
    StrategyAddon,
)
from continual_slam.strategies.addons.agem import project_gradients
from continual_slam.strategies.addons.base import trainable_parameters
from continual_slam.strategies.addons.mir import interference_scores

# every registered add-on once, on a one-network and on the dual strategy
COMBINATIONS = [
    "dual+generalizer.ewc",
    "expert+network.online_ewc",
    "general+network.si",
    "general+network.mas",
    "expert+network.distill",
    "general+network.agem",
    "expert+network.der",
    "general+network.mir",
]
ZERO_WEIGHT = {
    "ewc": {"ewc_lambda": 0.0},
    "online_ewc": {"ewc_lambda": 0.0},
    "si": {"si_c": 0.0},
    "mas": {"mas_lambda": 0.0},
    "distill": {"weight": 0.0},
}


def test_every_registered_addon_is_in_the_combinations_and_has_a_zero_weight():
    covered = {combination.split(".")[-1] for combination in COMBINATIONS}
    assert covered == set(ADDONS.names())
    # A-GEM and MIR have no weight; DER++ at alpha 0 still replays its samples (their loss)
    assert set(ZERO_WEIGHT) == covered - {"agem", "der", "mir"}


def _seed_buffer(strategy) -> None:
    if strategy.buffer is not None:
        triplets = SceneTriplets([tiny_scene(seed=9, environment="earlier", num_frames=4)])
        for index in range(2):
            strategy.buffer.add(ReplaySample.from_triplet(triplets[index], "earlier"))


FRAMES = 4  # two adapted frames per scene: enough to build and use every add-on's state
CYCLES = 1  # one update per adapted frame: the state and the penalties need no more


def _two_scenes(strategy):
    """Two scenes (the second one penalised by what the first left); the second's module."""
    _seed_buffer(strategy)
    first_scene = tiny_scene(seed=1, num_frames=FRAMES)
    run_scene(strategy, first_scene, index=0, update_cycles=CYCLES, min_distance_m=0.0)
    second_scene = tiny_scene(seed=2, num_frames=FRAMES)
    return run_scene(
        strategy, second_scene, index=1, seed=7, update_cycles=CYCLES, min_distance_m=0.0
    )


@pytest.mark.parametrize("combination", COMBINATIONS)
def test_state_round_trip_reproduces_the_next_scene_exactly(combination):
    first = make_strategy(combination, seed=0)
    _seed_buffer(first)
    first_scene = tiny_scene(seed=1, num_frames=FRAMES)
    run_scene(first, first_scene, index=0, update_cycles=CYCLES, min_distance_m=0.0)
    second = make_strategy(combination, seed=99)  # other weights, overwritten by the state
    second.load_state_dict(first.state_dict())
    next_scene = tiny_scene(seed=2, num_frames=FRAMES)
    a = run_scene(first, next_scene, index=1, seed=7, update_cycles=CYCLES, min_distance_m=0.0)
    b = run_scene(second, next_scene, index=1, seed=7, update_cycles=CYCLES, min_distance_m=0.0)
    assert (a.slam.trajectory()[1] == b.slam.trajectory()[1]).all()
    for name in first.learners:
        pa, pb = parameters_of(first.learners[name]), parameters_of(second.learners[name])
        assert all(torch.equal(pa[k], pb[k]) for k in pa), name


@pytest.mark.parametrize(
    "combination", [c for c in COMBINATIONS if c.split(".")[-1] in ZERO_WEIGHT]
)
def test_an_addon_of_weight_zero_changes_nothing(combination):
    addon = combination.split(".")[-1]
    bare = _two_scenes(make_strategy(combination.split("+")[0]))
    weightless = _two_scenes(make_strategy(combination, **{addon: ZERO_WEIGHT[addon]}))
    assert (bare.slam.trajectory()[1] == weightless.slam.trajectory()[1]).all()


def test_a_state_with_other_addons_is_refused():
    state = make_strategy("general+network.si").state_dict()
    with pytest.raises(ValueError, match="add-ons"):
        make_strategy("general+network.mas").load_state_dict(state)
    with pytest.raises(ValueError, match="adapting learners"):
        make_strategy("fixed+network.ewc")


class _Recorder(StrategyAddon):
    """Records every hook call as (hook, learner name)."""

    def __init__(self, calls: list, label: str) -> None:
        self.calls, self.label = calls, label

    def on_scene_start(self, learner, scene):
        self.calls.append((self.label, "scene_start", learner.name))

    def prepare_batch(self, learner, batch, online):
        self.calls.append((self.label, "prepare_batch", learner.name))
        return batch

    def extra_loss(self, learner, batch, prediction):
        self.calls.append((self.label, "extra_loss", learner.name))
        return super().extra_loss(learner, batch, prediction)

    def after_backward(self, learner, gradients):
        self.calls.append((self.label, "after_backward", learner.name))
        return gradients

    def after_frame(self, learner, online):
        self.calls.append((self.label, "after_frame", learner.name))

    def on_scene_end(self, learner, scene):
        self.calls.append((self.label, "scene_end", learner.name))


def test_hooks_run_in_order_after_the_strategys_and_see_its_scene_start():
    calls: list = []
    strategy = make_strategy("dual")
    strategy.addons = strategy._check_addons(
        {"generalizer": {"a": _Recorder(calls, "a"), "b": _Recorder(calls, "b")}}
    )
    run_scene(strategy, tiny_scene(num_frames=4), update_cycles=2, min_distance_m=0.0)
    cycle = [("a", "extra_loss"), ("b", "extra_loss"), ("a", "after_backward")]
    cycle += [("b", "after_backward")]
    frame = [("a", "prepare_batch"), ("b", "prepare_batch"), *cycle, *cycle]
    frame += [("a", "after_frame"), ("b", "after_frame")]
    expected = [("a", "scene_start"), ("b", "scene_start"), *frame, *frame]
    expected += [("a", "scene_end"), ("b", "scene_end")]
    assert [(label, hook) for label, hook, _ in calls] == expected  # 4 frames: 2 triplets
    assert {learner for *_, learner in calls} == {"generalizer"}


def test_gradients_an_addon_returns_are_what_the_optimiser_steps_on():
    class Zeroing(StrategyAddon):
        def after_backward(self, learner, gradients):
            return {name: torch.zeros_like(g) for name, g in gradients.items()}

    strategy = make_strategy("expert")
    strategy.addons = strategy._check_addons({"network": {"zero": Zeroing()}})
    before = parameters_of(strategy.learners["network"])
    run_scene(strategy, tiny_scene(num_frames=4), min_distance_m=0.0)
    after = parameters_of(strategy.learners["network"])
    assert all(torch.equal(before[k], after[k]) for k in before)  # Adam on zero gradients


class _Quadratic(nn.Module):
    """A stand-in learner: loss 0.5 * sum_k a_k (theta_k - c_k)^2 of one parameter vector."""

    name = "network"

    def __init__(self) -> None:
        super().__init__()
        self.theta = nn.Parameter(torch.zeros(3, dtype=torch.float64))
        self.a = torch.tensor([1.0, 4.0, 0.0], dtype=torch.float64)  # the last one: no loss
        self.c = torch.tensor([1.0, -0.5, 2.0], dtype=torch.float64)

    def loss(self) -> torch.Tensor:
        return 0.5 * (self.a * (self.theta - self.c) ** 2).sum()


def _si_scene(si: SiAddon, learner: _Quadratic, steps: int, lr: float, penalty=None) -> None:
    """Plain gradient descent on the quadratic (plus `penalty(theta)`), with SI's hooks."""
    si.on_scene_start(learner, SceneInfo("s", "e", 0))
    for _ in range(steps):
        learner.zero_grad()
        loss = learner.loss() + (0 if penalty is None else penalty())
        loss.backward()
        si.after_backward(learner, {"theta": learner.theta.grad})
        with torch.no_grad():
            learner.theta -= lr * learner.theta.grad
    si.after_frame(learner, None)
    si.on_scene_end(learner, SceneInfo("s", "e", 0))


def test_si_importance_is_each_parameters_share_of_the_loss_decrease_on_a_quadratic():
    learner, si = _Quadratic(), SiAddon(si_c=1.0, xi=1e-3)
    per_parameter = lambda: 0.5 * learner.a * (learner.theta.detach() - learner.c) ** 2  # noqa: E731
    start = per_parameter()
    _si_scene(si, learner, steps=4000, lr=5e-4)
    decrease = start - per_parameter()
    change = learner.theta.detach()  # from zero
    # omega_k -> the loss decrease due to theta_k as the steps shrink (here within 0.2 %)
    omega = si.importance["theta"] * (change**2 + si.xi)
    torch.testing.assert_close(omega, decrease, rtol=2e-3, atol=1e-12)
    assert si.importance["theta"][2] == 0  # a parameter the loss ignores is not important
    torch.testing.assert_close(si.anchor["theta"], learner.theta.detach())


def test_si_integrates_the_loss_without_its_own_penalty():
    learner, si = _Quadratic(), SiAddon(si_c=5.0, xi=1e-3)
    _si_scene(si, learner, steps=200, lr=1e-2)
    first_importance = si.importance["theta"].clone()
    with torch.no_grad():
        learner.theta.copy_(torch.tensor([-1.0, 1.0, 0.0], dtype=torch.float64))
    start = 0.5 * learner.a * (learner.theta.detach() - learner.c) ** 2
    begin = learner.theta.detach().clone()

    def penalty():
        return si.si_c * (si.importance["theta"] * (learner.theta - si.anchor["theta"]) ** 2).sum()

    _si_scene(si, learner, steps=4000, lr=2e-4, penalty=penalty)
    decrease = start - 0.5 * learner.a * (learner.theta.detach() - learner.c) ** 2
    omega = (si.importance["theta"] - first_importance) * (
        (learner.theta.detach() - begin) ** 2 + si.xi
    )
    torch.testing.assert_close(omega, decrease, rtol=5e-3, atol=1e-9)


def test_si_importance_is_clamped_at_zero_where_the_steps_raised_the_loss():
    """A parameter whose steps went uphill (as momentum can carry them past a minimum) has a
    negative path integral: its importance is zero, not negative (the SI authors' ReLU)."""
    learner, si = _Quadratic(), SiAddon(si_c=1.0, xi=1e-3)
    si.on_scene_start(learner, SceneInfo("s", "e", 0))
    for _ in range(100):
        learner.zero_grad()
        learner.loss().backward()
        si.after_backward(learner, {"theta": learner.theta.grad})
        with torch.no_grad():
            step = 1e-2 * learner.theta.grad
            step[0] = -step[0]  # theta_0 climbs the loss
            learner.theta -= step
    si.after_frame(learner, None)
    si.on_scene_end(learner, SceneInfo("s", "e", 0))
    assert float(si.importance["theta"][0]) == 0.0
    assert float(si.importance["theta"][1]) > 0.0


def _ewc_scene(ewc, learner: _Quadratic, steps: int, lr: float) -> list[torch.Tensor]:
    """Gradient descent on the quadratic plus EWC's penalty, with EWC's hooks; returns the
    loss' own gradient a (theta - c) at every step (without the penalty)."""
    ewc.on_scene_start(learner, SceneInfo("s", "e", 0))
    loss_gradients = []
    for _ in range(steps):
        learner.zero_grad()
        loss = learner.loss() + (ewc.penalty(learner) if ewc.penalty_active else 0)
        loss_gradients.append((learner.a * (learner.theta - learner.c)).detach().clone())
        loss.backward()
        ewc.after_backward(learner, {"theta": learner.theta.grad})
        with torch.no_grad():
            learner.theta -= lr * learner.theta.grad
    ewc.on_scene_end(learner, SceneInfo("s", "e", 0))
    return loss_gradients


def test_ewc_fisher_is_the_mean_squared_gradient_of_the_loss_without_its_penalty():
    """Known answer on a quadratic: from theta_0, gradient descent gives
    theta_t - c = (1 - lr a)^t (theta_0 - c), so the scene's empirical Fisher is
    mean_t a^2 (1 - lr a)^(2t) (theta_0 - c)^2; a second scene under a strong penalty adds the
    loss' own squared gradients alone (before, the penalty's gradient was counted too)."""
    from continual_slam.strategies.addons import EwcAddon

    learner, ewc = _Quadratic(), EwcAddon(ewc_lambda=1e6)
    steps, lr = 50, 0.05
    _ewc_scene(ewc, learner, steps, lr)
    t = torch.arange(steps, dtype=torch.float64)[:, None]
    analytic = (learner.a**2 * (1 - lr * learner.a) ** (2 * t) * learner.c**2).mean(dim=0)
    torch.testing.assert_close(ewc.importance["theta"], analytic)
    torch.testing.assert_close(ewc.anchor["theta"], learner.theta.detach())
    with torch.no_grad():
        learner.theta.copy_(torch.tensor([-1.0, 1.0, 0.0], dtype=torch.float64))
    first = ewc.importance["theta"].clone()
    loss_gradients = _ewc_scene(ewc, learner, steps=20, lr=1e-8)
    second = torch.stack(loss_gradients).pow(2).mean(dim=0)
    torch.testing.assert_close(ewc.importance["theta"], first + second)


def test_ewc_separate_keeps_each_scenes_anchor_and_fisher_and_sums_their_penalties():
    """Kirkpatrick's EWC: after two scenes the penalty is the sum of two quadratics, each at
    its scene's anchor with its scene's (analytic) Fisher; the online mode keeps one anchor."""
    from continual_slam.strategies.addons import EwcAddon

    learner, ewc = _Quadratic(), EwcAddon(ewc_lambda=2.0, mode="separate")
    fishers, anchors = [], []
    for start in ([0.0, 0.0, 0.0], [-1.0, 1.0, 0.5]):
        with torch.no_grad():
            learner.theta.copy_(torch.tensor(start, dtype=torch.float64))
        loss_gradients = _ewc_scene(ewc, learner, steps=30, lr=0.05)
        fishers.append(torch.stack(loss_gradients).pow(2).mean(dim=0))
        anchors.append(learner.theta.detach().clone())
    assert len(ewc.scene_penalties) == 2 and not ewc.importance
    for kept, fisher, anchor in zip(ewc.scene_penalties, fishers, anchors, strict=True):
        torch.testing.assert_close(kept["fisher"]["theta"], fisher)
        torch.testing.assert_close(kept["anchor"]["theta"], anchor)
    with torch.no_grad():
        learner.theta.copy_(torch.tensor([0.3, -0.2, 1.0], dtype=torch.float64))
    expected = sum(
        (f * (learner.theta.detach() - a) ** 2).sum() for f, a in zip(fishers, anchors, strict=True)
    )
    torch.testing.assert_close(ewc.penalty(learner), 0.5 * 2.0 * expected)


def test_ewc_separate_drops_the_oldest_scenes_beyond_its_byte_budget():
    from continual_slam.strategies.addons import EwcAddon

    learner = _Quadratic()
    one_scene = 2 * learner.theta.nbytes  # a Fisher and an anchor of one parameter vector
    ewc = EwcAddon(mode="separate", max_bytes=2 * one_scene)
    for _ in range(3):
        _ewc_scene(ewc, learner, steps=5, lr=0.05)
    assert len(ewc.scene_penalties) == 2 and ewc.dropped_scenes == 1
    assert ewc.counters() == {"scenes_kept": 2, "scenes_dropped": 1}
    with pytest.raises(ValueError, match="less than one scene's Fisher and anchor"):
        make_strategy("expert+network.ewc", ewc={"mode": "separate", "max_bytes": 16})
    with pytest.raises(ValueError, match="mode must be one of"):
        EwcAddon(mode="per_task")


def _learner_and_triplet():
    torch.manual_seed(0)
    learner = Learner("network", DepthNet(), PoseNet(), torch.optim.Adam)
    learner.eval()
    return learner, SceneTriplets([tiny_scene(seed=3, num_frames=3)])[0]


def test_mas_importance_is_zero_for_a_parameter_that_does_not_reach_the_outputs():
    learner, triplet = _learner_and_triplet()
    learner.depth_net.register_parameter("unused", nn.Parameter(torch.ones(4)))
    mas = MasAddon()
    mas.on_scene_start(learner, SceneInfo("s", "e", 0))
    mas.after_frame(learner, triplet)
    mas.on_scene_end(learner, SceneInfo("s", "e", 0))
    assert torch.equal(mas.importance["depth_net.unused"], torch.zeros(4))
    decoder = [v for k, v in mas.importance.items() if k.startswith("depth_net.decoder")]
    pose = [v for k, v in mas.importance.items() if k.startswith("pose_net.decoder")]
    assert sum(float(v.sum()) for v in decoder) > 0 and sum(float(v.sum()) for v in pose) > 0
    assert all((v >= 0).all() for v in mas.importance.values())
    assert all(not k.startswith(("depth_net.encoder", "pose_net.encoder")) for k in mas.importance)


def test_distillation_is_zero_at_scene_start_and_grows_as_the_learner_moves():
    learner, triplet = _learner_and_triplet()
    distill = DistillAddon(weight=1.0)
    distill.on_scene_start(learner, SceneInfo("s", "e", 0))
    loss = SelfSupervisedLoss()

    def distillation() -> float:
        prediction = forward_triplet(learner.depth_net, learner.pose_net, loss, triplet)
        return float(distill.extra_loss(learner, triplet, prediction))

    assert distillation() == 0.0
    with torch.no_grad():
        for parameter in learner.parameters():
            if parameter.requires_grad:
                parameter.add_(0.01)
    assert distillation() > 0.0
    state = distill.scene_state_dict()
    resumed = DistillAddon(weight=1.0)
    resumed.load_scene_state_dict(learner, state)
    for key, value in resumed.teacher.state_dict().items():
        assert torch.equal(value, distill.teacher.state_dict()[key])


def test_agem_projection_never_opposes_the_reference_and_keeps_agreeing_gradients():
    generator = torch.Generator().manual_seed(0)
    for _ in range(50):
        g = {"a": torch.randn(5, generator=generator), "b": torch.randn(2, 3, generator=generator)}
        r = {"a": torch.randn(5, generator=generator), "b": torch.randn(2, 3, generator=generator)}
        projected = project_gradients(g, r)
        dot = lambda x, y: sum(float((x[n] * y[n]).sum()) for n in x)  # noqa: E731
        if dot(g, r) >= 0:
            assert projected is g
        else:
            assert abs(dot(projected, r)) < 1e-5  # onto the plane orthogonal to the reference


def test_agem_backpropagates_the_online_loss_and_projects_against_the_replay_gradient():
    learner, online = _learner_and_triplet()
    replayed = SceneTriplets([tiny_scene(seed=8, num_frames=3)])[0]
    batch, loss, agem = collate_triplets([online, replayed]), SelfSupervisedLoss(), AGemAddon()
    parameters = trainable_parameters(learner)
    prediction = forward_triplet(learner.depth_net, learner.pose_net, loss, batch)
    total = prediction.terms.total + agem.extra_loss(learner, batch, prediction)
    per_sample = prediction.terms.total_per_sample
    torch.testing.assert_close(total, per_sample[0])  # the online triplet's loss alone

    def gradient_of(value):
        grads = torch.autograd.grad(value, list(parameters.values()), retain_graph=True)
        return dict(zip(parameters, grads, strict=True))

    online_gradient, replay_gradient = gradient_of(per_sample[0]), gradient_of(per_sample[1])
    projected = agem.after_backward(learner, gradient_of(total))
    dot = lambda x, y: sum(float((x[n] * y[n]).sum()) for n in x)  # noqa: E731
    norm = dot(replay_gradient, replay_gradient)
    assert dot(projected, replay_gradient) >= -1e-6 * norm  # -g does not raise the replay loss
    if dot(online_gradient, replay_gradient) >= 0:
        assert all(torch.allclose(projected[n], online_gradient[n]) for n in projected)


def test_mir_replays_the_most_interfered_candidate_and_leaves_the_weights_unchanged():
    # without the auto-mask the loss has no tie-breaking noise: the scores are deterministic
    loss = SelfSupervisedLoss(automask=False)
    strategy = make_strategy("general+network.mir", mir={"candidates": 3, "loss": loss})
    mir = strategy.addons["network"]["mir"]
    learner = strategy.learners["network"]
    _seed_buffer(strategy)  # two triplets of "earlier"
    strategy.run_scene_start(SceneInfo("s", "now", 0))
    online = SceneTriplets([tiny_scene(seed=3, num_frames=3)])[0]
    before = parameters_of(learner)
    generator_state = mir.generator.get_state()
    batch = mir.prepare_batch(learner, strategy.prepare_batch(learner, online, online), online)
    assert batch.batch_size == 2 and torch.equal(batch.target[:1], online.target)
    after = parameters_of(learner)
    assert all(torch.equal(before[k], after[k]) for k in before)  # the virtual step undone
    mir.generator.set_state(generator_state)  # the same draws again, scored here
    stored = strategy.buffer.sample(3, "earlier", mir.generator, replacement=False)
    assert len(stored) == 2  # distinct draws: both of the two stored ones
    drawn = [s.to_triplet() for s in stored]
    scores = interference_scores(learner, mir.loss, online, collate_triplets(drawn), mir.virtual_lr)
    assert torch.equal(batch.target[1:], drawn[int(scores.argmax())].target)
    # a candidate that is the online triplet itself: the virtual step lowers its loss
    itself = interference_scores(learner, mir.loss, online, online, virtual_lr=1e-3)
    assert float(itself[0]) < 0


def test_mir_scores_match_the_first_order_change_of_each_candidates_loss():
    # for a small step the score is -lr * <grad L_online, grad L_c>; in float32 the difference of
    # two nearly equal losses is off by up to several times at this step (measured: x0.56 - x3.8)
    learner, online = _learner_and_triplet()
    loss = SelfSupervisedLoss(automask=False)
    others = [SceneTriplets([tiny_scene(seed=seed, num_frames=3)])[0] for seed in (4, 5)]
    candidates = collate_triplets([online, *others])
    parameters = trainable_parameters(learner)

    def gradient(triplet, index=None):
        terms = forward_triplet(learner.depth_net, learner.pose_net, loss, triplet).terms
        value = terms.total if index is None else terms.total_per_sample[index]
        return torch.autograd.grad(value, list(parameters.values()), allow_unused=True)

    online_gradient = gradient(online)
    first_order = torch.tensor(
        [
            -sum(
                float((g.double() * c.double()).sum())
                for g, c in zip(online_gradient, gradient(candidates, index), strict=True)
                if g is not None and c is not None
            )
            for index in range(candidates.batch_size)
        ],
        dtype=torch.float64,
    )
    virtual_lr = 1e-5
    scores = interference_scores(learner, loss, online, candidates, virtual_lr).double()
    torch.testing.assert_close(scores, virtual_lr * first_order, rtol=1e-2, atol=0.0)


def test_mir_scores_see_one_auto_mask_noise_before_and_after_the_step():
    # the auto-mask's tie-breaking noise, drawn anew for each forward, swamped the scores
    learner, online = _learner_and_triplet()
    candidates = collate_triplets([SceneTriplets([tiny_scene(seed=4, num_frames=3)])[0], online])
    global_state = torch.get_rng_state()
    first = interference_scores(learner, SelfSupervisedLoss(), online, candidates, 1e-4)
    again = interference_scores(learner, SelfSupervisedLoss(), online, candidates, 1e-4)
    assert torch.equal(first, again)
    assert torch.equal(torch.get_rng_state(), global_state)


def test_der_stores_the_outputs_it_had_and_penalises_their_drift_when_replayed():
    learner, online = _learner_and_triplet()
    der, loss = DerAddon(UnboundedBuffer(seed=0), alpha=1.0), SelfSupervisedLoss()
    der.scene = SceneInfo("s", "e", 0)  # what the strategy sets before the hooks run

    def frame() -> float:
        batch = der.prepare_batch(learner, online, online)
        prediction = forward_triplet(learner.depth_net, learner.pose_net, loss, batch)
        drift = float(der.extra_loss(learner, batch, prediction).detach())
        der.after_frame(learner, online)
        return drift, batch.batch_size

    assert frame() == (0.0, 1)  # nothing stored yet: the online triplet alone
    (stored,) = [der.buffer.storage.get(e.key) for e in der.buffer.entries]
    assert set(stored.outputs) == {"disparity", "translation", "axis_angle"}
    outputs_bytes = sum(a.nbytes for a in stored.outputs.values())
    assert der.buffer.nbytes == stored.nbytes > outputs_bytes > 0  # in the byte budget
    unchanged, size = frame()  # the same weights: only the PNG rounding of the images differs
    assert size == 2
    with torch.no_grad():
        for parameter in trainable_parameters(learner).values():
            parameter.add_(0.01)
    moved, _ = frame()
    assert unchanged < 1e-3 < moved


def _addon_tensors(value, seen=None) -> list[torch.Tensor]:
    """Every tensor an add-on keeps: in its attributes, nested dicts, lists, tuples and helper
    objects (SceneMean) and modules (a teacher), not in a replay buffer or its loss."""
    seen = set() if seen is None else seen
    if id(value) in seen or isinstance(value, UnboundedBuffer | SelfSupervisedLoss):
        return []
    seen.add(id(value))
    if isinstance(value, torch.Tensor):
        return [value]
    if isinstance(value, nn.Module):
        return [*value.parameters(), *value.buffers()]
    if isinstance(value, dict):
        return [t for item in value.values() for t in _addon_tensors(item, seen)]
    if isinstance(value, list | tuple):
        return [t for item in value for t in _addon_tensors(item, seen)]
    if hasattr(value, "__dict__") and not isinstance(value, type):
        return [t for item in vars(value).values() for t in _addon_tensors(item, seen)]
    return []


@pytest.mark.parametrize("addon", ADDONS.names())
def test_addon_state_follows_the_learners_device_at_scene_start_and_on_resume(addon):
    """State saved on the CPU and loaded for learners on another device (`meta` here, a GPU in
    a run) lands on the learners' device at the next scene start and at an in-scene resume."""
    name = f"general+network.{addon}"
    trained = make_strategy(name)
    run_scene(trained, tiny_scene(num_frames=4), min_distance_m=0.0, update_cycles=1)
    state = trained.state_dict()
    trained.run_scene_start(SceneInfo("next", "toy", 1))
    scene_state = trained.scene_state_dict()
    for resume in (False, True):
        strategy = make_strategy(name)
        for learner in strategy.learners.values():
            learner.to("meta")
        strategy.load_state_dict(state)
        if resume:
            strategy.load_scene_state_dict(scene_state)
        else:
            strategy.run_scene_start(SceneInfo("next", "toy", 1))
        (kept,) = strategy.addons["network"].values()
        tensors = _addon_tensors(vars(kept))
        assert all(t.device.type == "meta" for t in tensors), (addon, resume)
        if addon in ("ewc", "online_ewc", "si", "mas", "distill"):
            assert tensors  # what it keeps between scenes, or its teacher


BATCH_ROLES = {name for name in ADDONS.names() if ADDONS.get(name).batch_role is not None}
ORDERED_PAIRS = [(a, b) for a in ADDONS.names() for b in ADDONS.names() if a != b]


def _pair_strategy(first: str, second: str):
    return make_strategy(f"general+network.{first}+network.{second}")


def _runs_cleanly(strategy) -> None:
    before = parameters_of(strategy.learners["network"])
    for index, environment in enumerate(("a", "b")):  # the second scene replays the first
        module = run_scene(
            strategy,
            tiny_scene(seed=index, environment=environment, num_frames=4),
            index=index,
            min_distance_m=0.0,
            update_cycles=1,
        )
        assert module.nonfinite_updates == 0
    after = parameters_of(strategy.learners["network"])
    assert any(not torch.equal(before[k], after[k]) for k in before)


@pytest.mark.parametrize("first, second", ORDERED_PAIRS)
def test_every_ordered_pair_of_addons_builds_or_is_refused_naming_both(first, second):
    try:
        _pair_strategy(first, second)
    except ValueError as error:
        assert f"{first!r} and {second!r}" in str(error), error
        assert {first, second} <= BATCH_ROLES  # only add-ons that rebuild the batch conflict


@pytest.mark.parametrize(
    "first, second",
    [
        pytest.param(
            a, b, marks=[] if {a, b} <= BATCH_ROLES else pytest.mark.slow, id=f"{a}-then-{b}"
        )
        for a, b in ORDERED_PAIRS
    ],
)
def test_every_accepted_pair_of_addons_adapts_without_faults(first, second):
    """Two scenes (the second replays the first) without a non-finite update (before, DER
    then MIR gave NaN on every update); the pairs of batch-changing add-ons run by default,
    the others (penalties and gradients only) slow-marked."""
    try:
        strategy = _pair_strategy(first, second)
    except ValueError:
        pytest.skip("refused when built (the test above)")
    _runs_cleanly(strategy)


def test_agem_reports_its_projected_and_constrained_steps_per_frame_and_per_scene():
    from continual_slam.evaluation.frame_diagnostics import addon_count_totals, frames_table

    strategy = make_strategy("general_agem")
    agem = strategy.addons["network"]["agem"]
    run_scene(strategy, tiny_scene(seed=0, environment="a", num_frames=4), min_distance_m=0.0)
    assert agem.constrained_steps == 0  # nothing replayed in the first environment
    module = run_scene(
        strategy, tiny_scene(seed=1, environment="b", num_frames=4), index=1, min_distance_m=0.0
    )
    totals = addon_count_totals(module.frame_records)
    # two triplets (frames 2 and 3), two update cycles each, all constrained by the replay
    assert totals["network_agem_constrained_steps"] == agem.constrained_steps == 4
    assert 0 <= totals["network_agem_projected_steps"] == agem.projections <= 4
    columns, rows = frames_table(module.frame_records, ["network"])
    column = columns.index("network_agem_constrained_steps")
    assert [row[column] for row in rows] == [None, None, 2, 2]


def test_agem_without_projection_trains_on_the_online_loss_and_keeps_its_gradients():
    """The ablation: the online triplet's loss alone is back-propagated (as A-GEM does), and no
    step is projected or even constrained."""
    from continual_slam.strategies.addons import AGemAddon

    learner, online = _learner_and_triplet()
    replayed = SceneTriplets([tiny_scene(seed=5, num_frames=3)])[0]
    batch = collate_triplets([online, replayed])
    loss = SelfSupervisedLoss(automask=False)
    prediction = forward_triplet(learner.depth_net, learner.pose_net, loss, batch)
    unprojected = AGemAddon(project=False)
    total = prediction.terms.total + unprojected.extra_loss(learner, batch, prediction)
    torch.testing.assert_close(total, prediction.terms.total_per_sample[0])
    gradients = {"w": torch.ones(3)}
    assert unprojected.after_backward(learner, gradients) is gradients
    assert unprojected.counters() == {"projected_steps": 0, "constrained_steps": 0}
