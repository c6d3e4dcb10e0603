"""Resizing samples while keeping their intrinsics right."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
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


#: how a loader brings an image of another aspect ratio to the configured size
FIT_POLICIES = ("resize", "crop")


@dataclass(frozen=True)
class ImageFit:
    """Maps native images of one size to height x width, with the matching intrinsics.

    policy "resize" scales each axis on its own (the aspect ratio may change); "crop" first cuts
    the largest centred window with the target aspect ratio, then scales it. Pixel centres sit at
    integer coordinates, so a crop at (x0, y0) moves the principal point by (-x0, -y0).
    native_size and size are (height, width).
    """

    native_size: tuple[int, int]
    size: tuple[int, int]
    policy: str = "resize"

    def __post_init__(self) -> None:
        if self.policy not in FIT_POLICIES:
            raise ValueError(
                f"resize policy must be one of {', '.join(FIT_POLICIES)}, got {self.policy!r}"
            )
        if min(self.native_size) < 1 or min(self.size) < 1:
            raise ValueError(f"image sizes must be positive, got {self.native_size} -> {self.size}")

    @property
    def crop_box(self) -> tuple[int, int, int, int]:
        """(y0, x0, height, width) of the native window that is scaled to `size`."""
        native_height, native_width = self.native_size
        height, width = self.size
        if self.policy == "resize":
            return 0, 0, native_height, native_width
        if native_width * height > width * native_height:  # native is wider: cut the sides
            crop_width = max(1, round(native_height * width / height))
            return 0, (native_width - crop_width) // 2, native_height, crop_width
        crop_height = max(1, round(native_width * height / width))
        return (native_height - crop_height) // 2, 0, crop_height, native_width

    def intrinsics(self, K_native: Tensor) -> Tensor:
        """(3, 3) intrinsics of the fitted image from those of the native one."""
        y0, x0, crop_height, crop_width = self.crop_box
        K = K_native.clone()
        K[..., 0, 2] -= x0
        K[..., 1, 2] -= y0
        return rescale_intrinsics(K, self.size[1] / crop_width, self.size[0] / crop_height)

    def image(self, image: np.ndarray, nearest: bool = False) -> np.ndarray:
        """(H, W[, C]) native array -> (height, width[, C]); nearest for depth or masks."""
        if image.shape[:2] != tuple(self.native_size):
            raise ValueError(f"image is {image.shape[:2]}, this fit expects {self.native_size}")
        y0, x0, crop_height, crop_width = self.crop_box
        image = image[y0 : y0 + crop_height, x0 : x0 + crop_width]
        height, width = self.size
        if image.shape[:2] == (height, width):
            return np.ascontiguousarray(image)
        if nearest:  # depth must not be blended across object boundaries
            interpolation = cv2.INTER_NEAREST
        elif height < crop_height:
            interpolation = cv2.INTER_AREA
        else:
            interpolation = cv2.INTER_LINEAR
        return cv2.resize(image, (width, height), interpolation=interpolation)
