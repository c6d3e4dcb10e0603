"""Velocity supervision for metric scale (paper eq. L_vel)."""

from __future__ import annotations

import torch


def velocity_loss(translations: torch.Tensor, distances_m: torch.Tensor) -> torch.Tensor:
    """Per-sample ``sum_s | ||t_s||_2 - distance_s |``.

    Args:
        translations: (B, S, 3) predicted translation to each source frame, in metres.
        distances_m: (B, S) travelled distance ``|speed| * dt`` to each source, in metres.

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
    return (torch.linalg.vector_norm(translations, dim=-1) - distances_m).abs().sum(dim=-1)
