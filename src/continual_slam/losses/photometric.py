"""Photometric error: SSIM dissimilarity plus L1 (Monodepth2 / paper eq. L_sim)."""

from __future__ import annotations

import torch
from kornia.metrics import ssim


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Per-pixel structural dissimilarity ``(1 - SSIM) / 2``, clamped to [0, 1], channel mean.

    Uses ``kornia.metrics.ssim`` with a 3x3 window. kornia's window is a sampled Gaussian with
    sigma 1.5 (weights about 0.31, 0.38, 0.31 per axis) and its ``padding="same"`` reflects the
    borders (torch ``"reflect"``, like Monodepth2's ``ReflectionPad2d(1)``); C1 = 0.01^2 and
    C2 = 0.03^2 for images in [0, 1]. Monodepth2 uses a uniform 3x3 average-pool window instead,
    so values differ slightly (up to a few 1e-2 on noise, far less on smooth images). The
    denominator ``eps`` is set to 0 as in Monodepth2, so identical images give exactly 0.

    Args:
        x: (B, C, H, W) image in [0, 1].
        y: (B, C, H, W) image in [0, 1].

    Returns:
        (B, 1, H, W) dissimilarity in [0, 1].
    """
    ssim_map = ssim(x, y, window_size=3, max_val=1.0, eps=0.0, padding="same")
    return ((1.0 - ssim_map) / 2.0).clamp(0.0, 1.0).mean(dim=1, keepdim=True)


def photometric_error(
    target: torch.Tensor, prediction: torch.Tensor, alpha: float = 0.85
) -> torch.Tensor:
    """Per-pixel ``alpha * SSIM dissimilarity + (1 - alpha) * mean_c |target - prediction|``.

    Args:
        target: (B, 3, H, W) image in [0, 1].
        prediction: (B, 3, H, W) reconstructed image in [0, 1].
        alpha: weight of the SSIM term.

    Returns:
        (B, 1, H, W) error.
    """
    if target.shape != prediction.shape:
        raise ValueError(
            f"target {tuple(target.shape)} and prediction {tuple(prediction.shape)} differ"
        )
    l1 = (target - prediction).abs().mean(dim=1, keepdim=True)
    return alpha * ssim_dissimilarity(target, prediction) + (1.0 - alpha) * l1
