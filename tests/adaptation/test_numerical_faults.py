"""Non-finite losses or gradients skip their update; too many in a row stop the scene."""

import numpy as np
import pytest
import torch
from tests.testing.engine import make_strategy, parameters_of, run_scene, tiny_scene

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.adaptation.scene import NumericalFaultError


def _nan_loss(learner) -> torch.Tensor:
    return torch.tensor(float("nan"))


def _nan_gradient(learner) -> torch.Tensor:
    """A finite loss (0) whose gradient is NaN: d sqrt(u) / du is inf at u = 0, times 0."""
    parameter = next(p for p in learner.parameters() if p.requires_grad)
    return torch.sqrt(parameter.sum() * 0.0)


def _inject(strategy, fault, on_calls: set[int] | None) -> list[int]:
    """Make strategy.extra_loss return `fault` on the given calls (None: every call)."""
    calls: list[int] = []

    def extra_loss(learner, batch, prediction):
        calls.append(len(calls))
        if on_calls is None or calls[-1] in on_calls:
            return fault(learner)
        return torch.zeros(())

    strategy.extra_loss = extra_loss
    return calls


@pytest.mark.parametrize("fault", [_nan_loss, _nan_gradient])
def test_a_faulty_update_changes_neither_weights_nor_optimiser_state(fault):
    strategy = make_strategy("expert")
    learner = strategy.odometry_learner()
    before = parameters_of(learner)
    _inject(strategy, fault, on_calls=None)
    module = run_scene(strategy, tiny_scene(num_frames=5), update_cycles=2, min_distance_m=0.0)
    assert module.nonfinite_updates == 3 * 2  # frames 2, 3 and 4 get 2 update cycles each
    after = parameters_of(learner)
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert learner.optimizer.state_dict()["state"] == {}  # never stepped
    _, poses = module.slam.trajectory()
    assert np.isfinite(np.asarray(poses)).all()


def test_the_run_goes_on_after_isolated_faults():
    strategy = make_strategy("expert")
    learner = strategy.odometry_learner()
    before = parameters_of(learner)
    _inject(strategy, _nan_loss, on_calls={1, 4})
    module = run_scene(strategy, tiny_scene(num_frames=6), update_cycles=2, min_distance_m=0.0)
    assert module.nonfinite_updates == 2 and module.consecutive_faults == 0
    after = parameters_of(learner)
    assert all(torch.isfinite(v).all() for v in after.values())
    assert any(not torch.equal(before[k], after[k]) for k in before)  # the good ones stepped
    _, poses = module.slam.trajectory()
    assert len(poses) == 6 and np.isfinite(np.asarray(poses)).all()


def test_too_many_faults_in_a_row_stop_the_scene_with_a_clear_error():
    strategy = make_strategy("expert")
    _inject(strategy, _nan_loss, on_calls=None)
    with pytest.raises(NumericalFaultError, match="3 updates in a row"):
        run_scene(
            strategy,
            tiny_scene(num_frames=6),
            update_cycles=2,
            min_distance_m=0.0,
            max_consecutive_faults=3,
        )


def test_the_fault_limit_must_be_positive():
    with pytest.raises(ValueError, match="max_consecutive_faults"):
        AdaptationOptions(max_consecutive_faults=0)
