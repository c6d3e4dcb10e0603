"""Comparing saved states (nested dicts / lists of tensors and plain values) exactly."""

from __future__ import annotations

import torch


def assert_same_state(first, second, path: str = "state") -> None:
    """Assert two nested states are equal, tensors bit for bit; the message names the key path."""
    if isinstance(first, dict):
        assert set(first) == set(second), path
        for key in first:
            assert_same_state(first[key], second[key], f"{path}.{key}")
    elif isinstance(first, list | tuple):
        assert len(first) == len(second), path
        for i, (a, b) in enumerate(zip(first, second, strict=True)):
            assert_same_state(a, b, f"{path}[{i}]")
    elif isinstance(first, torch.Tensor):
        assert torch.equal(first, second), path
    else:
        assert first == second, path
