"""Adaptive update cycles: a learner stops its cycles on a frame once a step lowered its loss by
less than `min_relative_decrease` of it, after at least `min_cycles` steps."""

import pytest
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.adaptation.adaptive_cycles import CycleStopRule
from continual_slam.adaptation.options import AdaptationOptions, AdaptiveCyclesOptions


def test_the_rule_stops_when_the_relative_decrease_falls_below_the_threshold():
    rule = CycleStopRule(min_relative_decrease=0.01, min_cycles=1)
    assert not rule.should_stop(1.0, 0.98, steps=1)  # 2 % lower
    assert rule.should_stop(1.0, 0.995, steps=1)  # 0.5 % lower
    assert rule.should_stop(1.0, 1.2, steps=1)  # higher
    assert not CycleStopRule(0.01, min_cycles=2).should_stop(1.0, 1.2, steps=1)
    assert CycleStopRule(0.0, 1).should_stop(-1.0, -0.5, steps=1)  # |loss| scales it
    assert not CycleStopRule(0.0, 1).should_stop(-1.0, -1.5, steps=1)
    assert CycleStopRule.from_options(AdaptiveCyclesOptions()) is None  # off by default


def _scheduled_extra_loss(strategy, schedule: dict[str, list[float]]) -> dict[str, list[int]]:
    """strategy.extra_loss returns schedule[learner][k] on a frame's k-th forward pass of that
    learner (a constant: the step still follows the self-supervised loss); returns the count of
    forward passes per learner and frame."""
    passes: dict[str, list[int]] = {name: [] for name in schedule}
    last_batch: dict[str, object] = {}

    def extra_loss(learner, batch, prediction):
        counts = passes[learner.name]
        if last_batch.get(learner.name) is not batch:  # one batch object per learner and frame
            last_batch[learner.name] = batch
            counts.append(0)
        counts[-1] += 1
        return torch.tensor(schedule[learner.name][counts[-1] - 1])

    strategy.extra_loss = extra_loss
    return passes


def _run(strategy, **adaptive) -> object:
    options = AdaptationOptions(
        update_cycles=5,
        min_distance_m=0.0,
        adaptive_cycles=AdaptiveCyclesOptions(**adaptive),
    )
    return run_scene(strategy, tiny_scene(num_frames=5), options=options)


def _steps(module, learner: str) -> list[int]:
    return [r.losses[learner].steps for r in module.frame_records if learner in r.losses]


def test_a_learner_stops_at_the_first_step_that_barely_lowered_its_loss():
    strategy = make_strategy("expert")  # its one learner: "network"
    # step 1 halves the loss, step 2 lowers it by 0.002 %: stop there, without a third step
    passes = _scheduled_extra_loss(strategy, {"network": [100.0, 50.0, 49.999, 10.0, 5.0]})
    module = _run(strategy, enabled=True, min_relative_decrease=0.01)
    assert _steps(module, "network") == [2, 2, 2]  # frames 2, 3 and 4
    assert passes["network"] == [3, 3, 3]
    last = [r.losses["network"].last for r in module.frame_records if r.losses]
    assert all(49.999 < value < 50.999 for value in last)  # the stopping pass's loss


def test_min_cycles_steps_come_before_the_rule():
    strategy = make_strategy("expert")
    passes = _scheduled_extra_loss(strategy, {"network": [100.0, 99.99, 99.98, 99.97, 99.96]})
    module = _run(strategy, enabled=True, min_relative_decrease=0.01, min_cycles=3)
    assert _steps(module, "network") == [3, 3, 3]
    assert passes["network"] == [4, 4, 4]


def test_only_the_named_learners_stop_early_and_disabled_keeps_every_cycle():
    flat = [100.0, 99.99, 99.98, 99.97, 99.96]
    strategy = make_strategy("dual")
    _scheduled_extra_loss(strategy, {"expert": flat, "generalizer": flat})
    module = _run(strategy, enabled=True, learners=["expert"])
    assert _steps(module, "expert") == [1, 1, 1]
    assert _steps(module, "generalizer") == [5, 5, 5]
    strategy = make_strategy("expert")
    _scheduled_extra_loss(strategy, {"network": flat})
    assert _steps(_run(strategy, enabled=False), "network") == [5, 5, 5]


def test_unknown_learners_and_impossible_options_are_refused():
    with pytest.raises(ValueError, match=r"learners names \['teacher'\], not learners"):
        _run(make_strategy("dual"), enabled=True, learners=["teacher"])
    with pytest.raises(ValueError, match="min_cycles must not exceed adaptation.update_cycles"):
        AdaptationOptions(update_cycles=2, adaptive_cycles=AdaptiveCyclesOptions(min_cycles=3))
    with pytest.raises(ValueError, match="min_relative_decrease must be finite"):
        AdaptiveCyclesOptions(min_relative_decrease=-0.1)
