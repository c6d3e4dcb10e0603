"""The networks' outputs in full precision whatever the decoder ran in."""

from __future__ import annotations

import torch
from torch import Tensor


def at_least_float32(output: Tensor) -> Tensor:
    """`output` as float32 where autocast computed it in a lower precision (float16, bfloat16);
    a float32 or float64 output (a network converted with `.double()`) is returned as it is."""
    if output.dtype in (torch.float32, torch.float64):
        return output
    return output.float()
