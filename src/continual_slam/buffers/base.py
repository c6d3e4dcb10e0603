"""ReplayBuffer: bookkeeping, budgets, sampling and state shared by every policy.

A policy (reservoir, fifo, ...) only decides which stored sample to evict and whether to admit
a new one; storage (RAM or disk) holds the bytes. Capacity is in samples, the byte budget in
bytes of stored samples; neither is ever exceeded after `add` returns.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from continual_slam.buffers.sample import ReplaySample
from continual_slam.buffers.storage import DiskStorage, MemoryStorage


@dataclass
class Entry:
    """What the buffer remembers about a stored sample without loading it."""

    key: int
    environment: str
    nbytes: int
    features: np.ndarray | None = None


class ReplayBuffer(ABC):
    """Base class. Subclasses implement `_admit` and `_choose_eviction`.

    capacity: most samples held (None = no limit); max_bytes: byte budget (None = no limit);
    storage: "memory" or "disk" (then storage_dir is the folder); seed: the buffer's own generator.
    """

    #: whether every sample must carry `features` (similarity-based policies)
    needs_features: bool = False

    def __init__(
        self,
        capacity: int | None = None,
        max_bytes: int | None = None,
        storage: str = "memory",
        storage_dir: str | Path | None = None,
        seed: int = 0,
    ) -> None:
        if capacity is not None and capacity < 1:
            raise ValueError(f"buffer capacity must be at least 1 sample, got {capacity}")
        if max_bytes is not None and max_bytes < 1:
            raise ValueError(f"buffer max_bytes must be positive, got {max_bytes}")
        if storage == "memory":
            self.storage = MemoryStorage()
        elif storage == "disk":
            if storage_dir is None:
                raise ValueError("a disk replay buffer needs storage_dir")
            self.storage = DiskStorage(storage_dir)
        else:
            raise ValueError(f"unknown buffer storage {storage!r}; valid: memory, disk")
        self.capacity = capacity
        self.max_bytes = max_bytes
        self.generator = torch.Generator().manual_seed(seed)
        self.entries: list[Entry] = []
        self.num_offered = 0
        self._next_key = 0

    # --- policy hooks -------------------------------------------------------------------------
    def _admit(self, sample: ReplaySample) -> bool:
        """Whether a new sample enters at all (before any eviction). Default: always."""
        return True

    @abstractmethod
    def _choose_eviction(self, incoming: ReplaySample) -> int:
        """Index into `entries` of the sample to evict for `incoming`, or -1 to drop `incoming`."""

    # --- public API ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.entries)

    @property
    def nbytes(self) -> int:
        return sum(e.nbytes for e in self.entries)

    def environments(self) -> list[str]:
        """Environments with at least one stored sample, in order of first appearance."""
        return list(dict.fromkeys(e.environment for e in self.entries))

    def add(self, sample: ReplaySample) -> bool:
        """Offer a sample; returns whether it was stored."""
        self.num_offered += 1
        if self.max_bytes is not None and sample.nbytes > self.max_bytes:
            return False
        if not self._admit(sample):
            return False
        while self._over_budget(sample):
            index = self._choose_eviction(sample)
            if index < 0:  # the policy keeps what it has and drops the newcomer
                return False
            self._evict(index)
        key = self._next_key
        self._next_key += 1
        self.storage.put(key, sample)
        self.entries.append(Entry(key, sample.environment, sample.nbytes, sample.features))
        return True

    def sample(
        self,
        n: int,
        environment: str | None = None,
        generator: torch.Generator | None = None,
        replacement: bool = True,
    ) -> list[ReplaySample]:
        """n samples drawn uniformly (from one environment if given), with replacement, or
        without it (distinct samples; all of them, in random order, where fewer are stored)."""
        candidates = [
            e for e in self.entries if environment is None or e.environment == environment
        ]
        if not candidates:
            where = f" of environment {environment!r}" if environment else ""
            raise LookupError(f"the replay buffer holds no sample{where}")
        generator = generator or self.generator
        if replacement:
            picks = torch.randint(len(candidates), (n,), generator=generator)
        else:
            picks = torch.randperm(len(candidates), generator=generator)[:n]
        return [self.storage.get(candidates[i].key) for i in picks.tolist()]

    def purge(self) -> None:
        """Drop evicted samples from storage for good (after a state without them was saved)."""
        self.storage.purge()

    def state_dict(self) -> dict:
        return {
            "policy": type(self).__name__,
            "capacity": self.capacity,
            "max_bytes": self.max_bytes,
            "entries": [
                (
                    e.key,
                    e.environment,
                    e.nbytes,
                    None if e.features is None else torch.from_numpy(e.features),
                )
                for e in self.entries
            ],
            "num_offered": self.num_offered,
            "next_key": self._next_key,
            "generator": self.generator.get_state(),
            "storage": self.storage.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        if state.get("policy") != type(self).__name__:
            raise ValueError(
                f"replay buffer state is for {state.get('policy')!r}, not {type(self).__name__!r}"
            )
        self.storage.load_state_dict(state["storage"])
        self.entries = [
            Entry(int(k), str(env), int(n), None if f is None else np.asarray(f, np.float32))
            for k, env, n, f in state["entries"]
        ]
        self.num_offered = int(state["num_offered"])
        self._next_key = int(state["next_key"])
        self.generator.set_state(state["generator"])

    # --- internals ----------------------------------------------------------------------------
    def _over_budget(self, incoming: ReplaySample) -> bool:
        if self.capacity is not None and len(self.entries) + 1 > self.capacity:
            return True
        return self.max_bytes is not None and self.nbytes + incoming.nbytes > self.max_bytes

    def _evict(self, index: int) -> None:
        entry = self.entries.pop(index)
        self.storage.delete(entry.key)

    def _random_index(self, upper: int) -> int:
        return int(torch.randint(upper, (1,), generator=self.generator))
