"""Edge-aware disparity smoothness (paper eq. L_sm)."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def edge_aware_smoothness(disparity: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Per-sample ``mean |dx S*| exp(-|dx I|) + mean |dy S*| exp(-|dy I|)``.

    ``S*`` is the disparity divided by its own per-sample spatial mean (not detached, as in
    Monodepth2), so the term is invariant to the disparity's scale; image gradients are averaged
    over channels. Every reduction keeps the batch axis, so each sample's value is independent of
    the rest of the batch.

    Args:
        disparity: (B, 1, H, W) disparity.
        image: (B, 3, H', W') image in [0, 1]; resized to (H, W) with antialiased bilinear
            interpolation (align_corners=False) when its size differs.

    Returns:
        (B,) smoothness per sample.
    """
    if disparity.ndim != 4 or disparity.shape[1] != 1:
        raise ValueError(f"disparity must have shape (B, 1, H, W), got {tuple(disparity.shape)}")
    if image.shape[-2:] != disparity.shape[-2:]:
        image = F.interpolate(
            image, size=disparity.shape[-2:], mode="bilinear", align_corners=False, antialias=True
        )
    # The small constant only guards an all-zero disparity; it is negligible for sigmoid outputs.
    normalised = disparity / (disparity.mean(dim=(2, 3), keepdim=True) + 1e-7)

    disp_dx = (normalised[..., :, :-1] - normalised[..., :, 1:]).abs()
    disp_dy = (normalised[..., :-1, :] - normalised[..., 1:, :]).abs()
    image_dx = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(dim=1, keepdim=True)
    image_dy = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(dim=1, keepdim=True)

    smooth_x = (disp_dx * torch.exp(-image_dx)).mean(dim=(1, 2, 3))
    smooth_y = (disp_dy * torch.exp(-image_dy)).mean(dim=(1, 2, 3))
    return smooth_x + smooth_y
