"""Velocity supervision for metric scale (paper eq. L_vel)."""

from __future__ import annotations

from typing import Literal

import torch

VelocityReduction = Literal["mean", "sum"]
VELOCITY_REDUCTIONS: tuple[str, ...] = ("mean", "sum")


def velocity_loss(
    translations: torch.Tensor,
    distances_m: torch.Tensor,
    reduction: VelocityReduction = "mean",
) -> torch.Tensor:
    """Per-sample ``| ||t_s||_2 - distance_s |``, averaged (``"mean"``) or summed (``"sum"``)
    over the S source frames.

    ``"mean"`` is the authors' reduction (CL-SLAM 4ac27f6 divides the sum by the number of
    source frames), so the published lambda = 0.05 weighs the term as in their runs. The paper's
    equation does not say; ``"sum"`` gives the term S times that weight (2x for a triplet).

    Args:
        translations: (B, S, 3) predicted translation to each source frame, in metres.
        distances_m: (B, S) travelled distance ``|speed| * dt`` to each source, in metres.
        reduction: how the S per-source terms are combined.

    Returns:
        (B,) loss per sample.
    """
    if translations.ndim != 3 or translations.shape[-1] != 3:
        raise ValueError(f"translations must be (B, S, 3), got {tuple(translations.shape)}")
    if distances_m.shape != translations.shape[:-1]:
        raise ValueError(
            f"distances_m {tuple(distances_m.shape)} must be (B, S) matching "
            f"translations {tuple(translations.shape)}"
        )
    errors = (torch.linalg.vector_norm(translations, dim=-1) - distances_m).abs()
    if reduction == "mean":
        return errors.mean(dim=-1)
    if reduction == "sum":
        return errors.sum(dim=-1)
    raise ValueError(f"velocity reduction must be one of {VELOCITY_REDUCTIONS}, got {reduction!r}")
