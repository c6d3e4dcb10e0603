"""The online loop's policy for faulty input: skip and count, or hold the last valid speed."""

from dataclasses import replace

import pytest
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.adaptation.input_guard import InputGuard
from continual_slam.data.types import Frame


def _frame(index, timestamp_s, speed_mps=5.0, size=(8, 12)) -> Frame:
    return Frame(torch.rand(3, *size), torch.eye(3), timestamp_s, speed_mps, index)


def test_good_frames_pass_unchanged():
    guard = InputGuard()
    frames = [_frame(i, 0.1 * i) for i in range(4)]
    assert [guard.admit(f) for f in frames] == frames
    assert sum(guard.counts.values()) == 0


@pytest.mark.parametrize("timestamp_s", [0.1, 0.05, float("nan"), float("inf")])
def test_a_timestamp_not_after_the_previous_skips_the_frame(timestamp_s):
    guard = InputGuard()
    guard.admit(_frame(0, 0.0))
    guard.admit(_frame(1, 0.1))
    assert guard.admit(_frame(2, timestamp_s)) is None
    assert guard.counts["frames_bad_timestamp"] == 1
    assert guard.last_skip_reason == "bad_timestamp"
    assert guard.admit(_frame(3, 0.3)) is not None  # compared with the last accepted frame


def test_a_resolution_change_or_nan_image_skips_the_frame():
    guard = InputGuard()
    guard.admit(_frame(0, 0.0))
    assert guard.admit(_frame(1, 0.1, size=(16, 24))) is None
    broken = _frame(2, 0.2)
    broken.image[0, 0, 0] = float("nan")
    assert guard.admit(broken) is None
    assert guard.counts["frames_bad_image"] == 2
    assert guard.last_skip_reason == "bad_image"
    assert guard.admit(_frame(3, 0.3)) is not None


@pytest.mark.parametrize("speed_mps", [float("nan"), -1.0, 500.0, float("inf")])
def test_an_implausible_speed_is_replaced_by_the_last_valid_one(speed_mps):
    guard = InputGuard(max_speed_mps=70.0)
    guard.admit(_frame(0, 0.0, speed_mps=4.0))
    admitted = guard.admit(_frame(1, 0.1, speed_mps=speed_mps))
    assert admitted is not None and admitted.speed_mps == 4.0
    assert guard.counts["speed_readings_replaced"] == 1


def test_an_implausible_first_speed_becomes_zero():
    admitted = InputGuard().admit(_frame(0, 0.0, speed_mps=float("nan")))
    assert admitted.speed_mps == 0.0


def test_the_guard_state_round_trips():
    guard = InputGuard()
    guard.admit(_frame(0, 0.0))
    guard.admit(_frame(1, 0.0))
    restored = InputGuard()
    restored.load_state_dict(guard.state_dict())
    assert restored.state_dict() == guard.state_dict()


def test_the_limit_must_be_positive():
    with pytest.raises(ValueError, match="max_speed_mps"):
        InputGuard(max_speed_mps=0.0)


class FaultyScene:
    """A toy scene whose frame 3 repeats frame 2's timestamp and frame 5 reports NaN speed."""

    def __init__(self) -> None:
        self.scene = tiny_scene(num_frames=7)
        self.scene_name, self.environment = self.scene.scene_name, self.scene.environment

    def __len__(self) -> int:
        return len(self.scene)

    def __getitem__(self, index: int) -> Frame:
        frame = self.scene[index]
        if index == 3:
            return replace(frame, timestamp_s=self.scene[2].timestamp_s)
        if index == 5:
            return replace(frame, speed_mps=float("nan"))
        return frame


def test_the_online_loop_applies_the_policy_and_goes_on():
    module = run_scene(make_strategy("expert"), FaultyScene(), update_cycles=1, min_distance_m=0.0)
    assert module.input_guard.counts == {
        "frames_bad_timestamp": 1,
        "frames_bad_image": 0,
        "speed_readings_replaced": 1,
    }
    frame_indices, poses = module.slam.trajectory()
    assert list(frame_indices) == [0, 1, 2, 4, 5, 6]
    assert torch.isfinite(torch.as_tensor(poses)).all()
