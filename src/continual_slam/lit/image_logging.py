"""Pictures for the experiment logger: W&B gets images, file-based loggers get PNGs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lightning.pytorch.loggers import Logger, WandbLogger
from lightning.pytorch.utilities import rank_zero_only
from matplotlib import colormaps
from PIL import Image
from torch import Tensor


def colorize_disparity(disparity: Tensor) -> np.ndarray:
    """(1, H, W) disparity -> (H, W, 3) uint8, magma colour map, normalised per image."""
    d = disparity.detach().float().cpu()[0].numpy()
    low, high = np.percentile(d, 1), np.percentile(d, 99)
    normalised = np.clip((d - low) / max(high - low, 1e-8), 0.0, 1.0)
    return (colormaps["magma"](normalised)[..., :3] * 255).astype(np.uint8)


def to_uint8(image: Tensor) -> np.ndarray:
    """(3, H, W) RGB in [0, 1] -> (H, W, 3) uint8."""
    return (image.detach().float().cpu().clamp(0, 1).permute(1, 2, 0).numpy() * 255).astype(
        np.uint8
    )


@rank_zero_only  # writes files itself (file-based loggers): once, not on every DDP rank
def log_image_pairs(
    loggers: list[Logger], key: str, images: Tensor, disparities: Tensor, step: int
) -> None:
    """Log each image above its disparity map.

    images: (N, 3, H, W) in [0, 1]; disparities: (N, 1, H, W).
    """
    panels = [
        np.concatenate([to_uint8(img), colorize_disparity(disp)], axis=0)
        for img, disp in zip(images, disparities, strict=True)
    ]
    for logger in loggers:
        if isinstance(logger, WandbLogger):
            logger.log_image(key=key, images=panels, step=step)
        elif logger.log_dir is not None:
            folder = Path(logger.log_dir) / "images"
            folder.mkdir(parents=True, exist_ok=True)
            for i, panel in enumerate(panels):
                name = f"{key.replace('/', '_')}_step{step:07d}_{i}.png"
                Image.fromarray(panel).save(folder / name)


__all__ = ["colorize_disparity", "log_image_pairs", "to_uint8"]
