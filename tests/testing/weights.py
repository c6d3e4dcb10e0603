"""Weights for checkpoint tests."""

import torch
from torch import nn


def randomise(module: nn.Module) -> nn.Module:
    """Non-trivial weights and batch-norm statistics, so that a misplaced tensor shows; the
    module in eval mode."""
    with torch.no_grad():
        for name, tensor in module.state_dict().items():
            if name.endswith("running_var"):
                tensor.uniform_(0.5, 1.5)
            elif tensor.is_floating_point():
                tensor.normal_(0.0, 0.05)
    return module.eval()
