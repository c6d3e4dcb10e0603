import pytest

from continual_slam.adaptation.frame_gate import MinDistanceGate
from continual_slam.data.types import Frame


def _frames(speeds_mps, dt_s=0.1):
    return [
        Frame(image=None, K=None, timestamp_s=i * dt_s, speed_mps=v, index=i)
        for i, v in enumerate(speeds_mps)
    ]


def test_a_stop_of_twenty_frames_uses_none_of_them_and_loses_no_distance():
    speeds = [10.0] * 5 + [0.0] * 20 + [10.0] * 5
    gate = MinDistanceGate(0.2)
    decisions = [gate.offer(f) for f in _frames(speeds)]
    used = [i for i, d in enumerate(decisions) if d is not None]
    assert not any(6 <= i <= 24 for i in used), "standing still must not give used frames"
    total_driven = sum(0.5 * (a + b) * 0.1 for a, b in zip(speeds, speeds[1:], strict=False))
    assert sum(d for d in decisions if d is not None) == pytest.approx(total_driven)


def test_slow_motion_accumulates_until_min_distance():
    gate = MinDistanceGate(0.2)
    decisions = [gate.offer(f) for f in _frames([0.5] * 12)]  # 0.05 m per frame
    assert decisions[0] == 0.0
    assert [i for i, d in enumerate(decisions) if d is not None] == [0, 4, 8]
    assert decisions[4] == pytest.approx(0.2)


def test_negative_min_distance_is_refused():
    with pytest.raises(ValueError, match="non-negative"):
        MinDistanceGate(-0.1)
