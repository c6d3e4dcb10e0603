"""Freezing and unfreezing of network parts."""

from __future__ import annotations

from torch import nn


def set_requires_grad(module: nn.Module, flag: bool) -> None:
    """Set ``requires_grad`` of all parameters and switch the module to train (True) or eval
    (False) mode, so that a frozen part's batch norm also stops updating its running statistics.
    """
    for parameter in module.parameters():
        parameter.requires_grad_(flag)
    module.train(flag)


def is_frozen(module: nn.Module) -> bool:
    """True when no parameter takes gradients and the module (batch norm) is in eval mode."""
    return not any(p.requires_grad for p in module.parameters()) and not any(
        m.training for m in module.modules()
    )
