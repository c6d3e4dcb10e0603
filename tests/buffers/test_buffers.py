"""Replay buffer invariants, over every registered policy where they apply."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from continual_slam.buffers import DiversityBuffer, ReplaySample, ReservoirBuffer
from continual_slam.data.types import Triplet
from continual_slam.registry import BUFFERS


def _triplet(value: float, height: int = 4, width: int = 6) -> Triplet:
    image = torch.full((1, 3, height, width), value)
    return Triplet(
        earlier=image,
        target=image.clone(),
        later=image.clone(),
        K=torch.eye(3)[None],
        distances_m=torch.tensor([[0.5, 0.6]]),
    )


def _sample(i: int, environment: str = "a", features=None) -> ReplaySample:
    sample = ReplaySample.from_triplet(_triplet((i % 250) / 255.0), environment)
    sample.features = None if features is None else np.asarray(features, np.float32)
    return sample


def _features(i: int) -> np.ndarray:
    rng = np.random.default_rng(i)
    return rng.normal(size=8)


def _make(name: str, **kwargs):
    cls = BUFFERS.get(name)
    return cls(**kwargs)


def _tagged(i: int, environment: str = "a") -> ReplaySample:
    return _sample(i, environment, features=_features(i))


@pytest.mark.parametrize("name", BUFFERS.names())
def test_capacity_is_never_exceeded(name):
    buffer = _make(name, capacity=5, seed=0)
    for i in range(40):
        buffer.add(_tagged(i, "a" if i % 3 else "b"))
        assert len(buffer) <= 5


@pytest.mark.parametrize("name", BUFFERS.names())
def test_byte_budget_is_never_exceeded(name):
    one = _tagged(0).nbytes
    buffer = _make(name, capacity=None, max_bytes=int(3.5 * one), seed=0)
    for i in range(30):
        buffer.add(_tagged(i))
        assert buffer.nbytes <= 3.5 * one
    assert len(buffer) >= 1


@pytest.mark.parametrize("name", BUFFERS.names())
def test_sampling_is_deterministic_by_seed_and_state_round_trips(name):
    def filled(seed: int):
        buffer = _make(name, capacity=6, seed=seed)
        for i in range(20):
            buffer.add(_tagged(i, "a" if i % 2 else "b"))
        return buffer

    a, b = filled(3), filled(3)
    draws_a = [s.images_png[1] for s in a.sample(10)]
    assert draws_a == [s.images_png[1] for s in b.sample(10)]
    restored = _make(name, capacity=6, seed=999)
    restored.load_state_dict(a.state_dict())
    assert [s.images_png[1] for s in restored.sample(5)] == [s.images_png[1] for s in a.sample(5)]


def test_samples_decode_to_the_stored_triplet():
    triplet = _triplet(0.4)
    sample = ReplaySample.from_triplet(triplet, "a")
    decoded = sample.to_triplet()
    assert torch.allclose(decoded.target, triplet.target, atol=1 / 255)
    assert torch.equal(decoded.K, triplet.K) and torch.equal(
        decoded.distances_m, triplet.distances_m
    )


def test_reservoir_keeps_every_offered_sample_with_equal_probability():
    capacity, offered, trials = 5, 20, 400
    counts = np.zeros(offered)
    for trial in range(trials):
        buffer = ReservoirBuffer(capacity=capacity, seed=trial)
        samples = [_sample(i) for i in range(offered)]
        for s in samples:
            buffer.add(s)
        kept = {buffer.storage.get(e.key).images_png[1] for e in buffer.entries}
        for i, s in enumerate(samples):
            counts[i] += s.images_png[1] in kept
    expected = trials * capacity / offered  # 100 per sample
    chi_square = ((counts - expected) ** 2 / expected).sum()
    assert chi_square < 43.8, f"reservoir is not uniform: counts {counts}"  # chi2(19) p = 0.001
    first_half, second_half = counts[:10].sum(), counts[10:].sum()
    assert abs(first_half - second_half) < 0.15 * counts.sum()


def test_fifo_evicts_the_oldest():
    buffer = _make("fifo", capacity=3)
    for i in range(5):
        buffer.add(_sample(i))
    kept = [
        buffer.storage.get(e.key).to_triplet().target[0, 0, 0, 0].item() for e in buffer.entries
    ]
    assert np.allclose(kept, [2 / 255, 3 / 255, 4 / 255], atol=1e-6)


def test_balanced_gives_each_environment_an_equal_share():
    buffer = _make("balanced", capacity=6, seed=0)
    for i in range(30):
        buffer.add(_sample(i, "a"))
    for i in range(6):
        buffer.add(_sample(100 + i, "b"))
    counts = {env: sum(e.environment == env for e in buffer.entries) for env in ("a", "b")}
    assert counts == {"a": 3, "b": 3}


def test_unbounded_keeps_everything_until_a_limit_then_drops_newcomers():
    buffer = _make("unbounded", capacity=3)
    for i in range(5):
        buffer.add(_sample(i))
    assert len(buffer) == 3 and buffer.num_offered == 5


def test_diversity_rejects_redundant_samples_and_evicts_the_most_redundant():
    buffer = DiversityBuffer(capacity=3, similarity_threshold=0.95)
    assert buffer.add(_sample(0, features=[1, 0, 0]))
    assert not buffer.add(_sample(1, features=[1, 0.01, 0])), "near-duplicate must be rejected"
    assert buffer.add(_sample(2, features=[0.8, 0.6, 0]))
    assert buffer.add(_sample(3, features=[0, 0, 1]))
    # full; a new distinct sample evicts the stored one with the largest summed similarity
    stored = np.array([[1, 0, 0], [0.8, 0.6, 0], [0, 0, 1]], float)
    similarity = stored @ stored.T
    np.fill_diagonal(similarity, 0)
    most_redundant = int(similarity.sum(1).argmax())
    keys_before = [e.key for e in buffer.entries]
    assert buffer.add(_sample(4, features=[0, 1, 0.2]))
    assert keys_before[most_redundant] not in [e.key for e in buffer.entries]
    with pytest.raises(ValueError, match="needs features"):
        buffer.add(_sample(5))


def test_sampling_an_empty_environment_names_it():
    buffer = _make("unbounded")
    buffer.add(_sample(0, "a"))
    with pytest.raises(LookupError, match="environment 'b'"):
        buffer.sample(1, environment="b")


def test_disk_storage_keeps_evicted_files_until_purge(tmp_path):
    buffer = _make("fifo", capacity=2, storage="disk", storage_dir=tmp_path)
    for i in range(3):
        buffer.add(_sample(i))
    assert len(list(tmp_path.glob("sample_*.pt"))) == 3  # the evicted one stays for the old state
    buffer.purge()
    assert len(list(tmp_path.glob("sample_*.pt"))) == 2
    restored = _make("fifo", capacity=2, storage="disk", storage_dir=tmp_path)
    restored.load_state_dict(buffer.state_dict())
    assert len(restored.sample(3)) == 3


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"capacity": 0}, "capacity"),
        ({"max_bytes": 0}, "max_bytes"),
        ({"storage": "cloud"}, "storage"),
    ],
)
def test_impossible_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _make("reservoir", **kwargs)
