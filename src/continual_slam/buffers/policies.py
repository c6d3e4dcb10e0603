"""Replay policies: which samples to keep when capacity or the byte budget is reached."""

from __future__ import annotations

from collections import Counter

import numpy as np

from continual_slam.buffers.base import ReplayBuffer
from continual_slam.buffers.sample import ReplaySample
from continual_slam.registry import BUFFERS


@BUFFERS.register("unbounded")
class UnboundedBuffer(ReplayBuffer):
    """Keep everything (the paper's buffer); at a limit, newcomers are dropped, nothing evicted."""

    def _choose_eviction(self, incoming: ReplaySample) -> int:
        return -1


@BUFFERS.register("fifo")
class FifoBuffer(ReplayBuffer):
    """First in, first out: the oldest sample makes room."""

    def _choose_eviction(self, incoming: ReplaySample) -> int:
        return 0


@BUFFERS.register("reservoir")
class ReservoirBuffer(ReplayBuffer):
    """Uniform reservoir sampling: every sample offered so far is held with equal probability.

    Algorithm R: the n-th offered sample replaces a uniformly chosen stored one with probability
    capacity / n. Under a byte budget, random stored samples make further room.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._slot: int | None = None

    def _admit(self, sample: ReplaySample) -> bool:
        self._slot = None
        if self.capacity is None or len(self.entries) < self.capacity:
            return True
        j = self._random_index(self.num_offered)
        if j >= self.capacity:
            return False
        self._slot = j
        return True

    def _choose_eviction(self, incoming: ReplaySample) -> int:
        if self._slot is not None and self._slot < len(self.entries):
            slot, self._slot = self._slot, None
            return slot
        return self._random_index(len(self.entries))


@BUFFERS.register("balanced")
class BalancedBuffer(ReplayBuffer):
    """Equal share per environment: a random sample of the largest environment makes room."""

    def _choose_eviction(self, incoming: ReplaySample) -> int:
        stored = Counter(entry.environment for entry in self.entries)
        after = stored + Counter([incoming.environment])
        # the stored environment that would be largest; ties go to the newcomer's own
        victim = max(stored, key=lambda env: (after[env], env == incoming.environment))
        indices = [i for i, e in enumerate(self.entries) if e.environment == victim]
        return indices[self._random_index(len(indices))]


@BUFFERS.register("diversity")
class DiversityBuffer(ReplayBuffer):
    """CoVIO-style: admit a sample only if it is unlike every stored one; evict the most redundant.

    Needs `features` on every sample (e.g. mean-pooled depth-encoder features). A sample is admitted
    when its maximum cosine similarity to the stored samples is below `similarity_threshold`; when
    full, the stored sample with the largest summed similarity to the others is evicted.
    """

    needs_features = True

    def __init__(self, *args, similarity_threshold: float = 0.95, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not -1.0 <= similarity_threshold <= 1.0:
            raise ValueError(f"similarity_threshold must be in [-1, 1], got {similarity_threshold}")
        self.similarity_threshold = similarity_threshold

    def _stored_features(self) -> np.ndarray:
        return np.stack([_unit(e.features) for e in self.entries])

    def _admit(self, sample: ReplaySample) -> bool:
        if sample.features is None:
            raise ValueError("the diversity buffer needs features on every sample")
        if not self.entries:
            return True
        similarity = self._stored_features() @ _unit(sample.features)
        return float(similarity.max()) < self.similarity_threshold

    def _choose_eviction(self, incoming: ReplaySample) -> int:
        features = self._stored_features()
        similarity = features @ features.T
        np.fill_diagonal(similarity, 0.0)
        return int(similarity.sum(axis=1).argmax())


def _unit(features: np.ndarray) -> np.ndarray:
    vector = np.asarray(features, np.float64).ravel()
    return vector / max(float(np.linalg.norm(vector)), 1e-12)
