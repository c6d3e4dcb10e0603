"""Replay buffers: storage (RAM or disk) kept apart from policy (what to keep, what to evict)."""

from continual_slam.buffers.base import ReplayBuffer
from continual_slam.buffers.policies import (
    BalancedBuffer,
    DiversityBuffer,
    FifoBuffer,
    ReservoirBuffer,
    UnboundedBuffer,
)
from continual_slam.buffers.sample import ReplaySample

__all__ = [
    "BalancedBuffer",
    "DiversityBuffer",
    "FifoBuffer",
    "ReplayBuffer",
    "ReplaySample",
    "ReservoirBuffer",
    "UnboundedBuffer",
]
