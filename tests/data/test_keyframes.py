import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continual_slam.adaptation.frame_gate import MinDistanceGate
from continual_slam.data.keyframes import keyframe_indices
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets
from continual_slam.data.types import Frame


@settings(max_examples=60, deadline=None)
@given(
    speeds=st.lists(st.floats(0.0, 15.0), min_size=1, max_size=40),
    min_distance_m=st.sampled_from([0.0, 0.05, 0.2, 1.0]),
)
def test_keyframes_are_exactly_the_frames_the_online_gate_uses(speeds, min_distance_m):
    times = np.arange(len(speeds)) * 0.1
    gate = MinDistanceGate(min_distance_m)
    offered = [
        gate.offer(Frame(image=None, K=None, timestamp_s=t, speed_mps=v, index=i))
        for i, (t, v) in enumerate(zip(times, speeds, strict=True))
    ]
    indices, distances = keyframe_indices(times, np.asarray(speeds), min_distance_m)
    assert indices.tolist() == [i for i, d in enumerate(offered) if d is not None]
    assert distances.tolist() == [d for d in offered if d is not None]


def test_a_stop_gives_no_keyframes_and_its_distance_is_kept():
    speeds = np.array([10.0] * 5 + [0.0] * 20 + [10.0] * 5)
    indices, distances = keyframe_indices(np.arange(30) * 0.1, speeds, 0.2)
    assert not any(6 <= i <= 24 for i in indices)
    assert distances.sum() == pytest.approx(np.sum(0.5 * (speeds[1:] + speeds[:-1]) * 0.1))


def test_keyframe_triplets_carry_the_distance_driven_over_skipped_frames():
    scene = ToyScene(num_frames=12, height=16, width=48, seed=1, fps=30.0)
    all_frames = SceneTriplets([scene])
    keyframes, distances = keyframe_indices(scene.times_s, scene.speeds_mps, 0.5)
    sparse = SceneTriplets([scene], min_distance_m=0.5)
    assert len(all_frames) == 10 and len(sparse) == len(keyframes) - 2 < 10
    first = sparse[0]
    np.testing.assert_array_equal(first.target.numpy(), scene[int(keyframes[1])].image[None])
    np.testing.assert_allclose(first.distances_m.numpy()[0], distances[1:3], rtol=1e-6)
    assert first.distances_m.min() >= 0.5


def test_keyframe_selection_refuses_scenes_without_times_or_speeds():
    with pytest.raises(ValueError, match="times_s / speeds_mps"):
        SceneTriplets([[None, None, None]], min_distance_m=0.2)
    with pytest.raises(ValueError, match="non-negative"):
        keyframe_indices(np.zeros(3), np.zeros(3), -1.0)
