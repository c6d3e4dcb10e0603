"""Resizing samples while keeping their intrinsics right."""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.geometry import rescale_intrinsics


def resize_images(images: Tensor, height: int, width: int) -> Tensor:
    """(B, C, H, W) -> (B, C, height, width), area-averaged when shrinking, bilinear otherwise."""
    if images.shape[-2:] == (height, width):
        return images
    shrinking = images.shape[-2] >= height and images.shape[-1] >= width
    if shrinking:
        return F.interpolate(images, size=(height, width), mode="area")
    return F.interpolate(images, size=(height, width), mode="bilinear", align_corners=False)


def resize_triplet(triplet: Triplet, height: int, width: int) -> Triplet:
    """The triplet at another image size; K scales with the image, the mask stays binary."""
    old_height, old_width = triplet.target.shape[-2:]
    if (old_height, old_width) == (height, width):
        return triplet
    mask = triplet.valid_mask
    return Triplet(
        earlier=resize_images(triplet.earlier, height, width),
        target=resize_images(triplet.target, height, width),
        later=resize_images(triplet.later, height, width),
        K=rescale_intrinsics(triplet.K, width / old_width, height / old_height),
        distances_m=triplet.distances_m,
        valid_mask=None
        if mask is None
        else (F.interpolate(mask, size=(height, width), mode="nearest") > 0.5).float(),
    )
