"""Training augmentation of triplets: Monodepth2's horizontal flip and colour jitter.

The authors pre-train with it (CL-SLAM 4ac27f6, `datasets/utils.py`: each sample is flipped with
probability 0.5 and colour-jittered with probability 0.5, brightness, contrast and saturation
factors in [0.8, 1.2], hue shift in [-0.1, 0.1], the same draw for all three frames of the
sample); online adaptation does not augment. The flip mirrors the whole triplet, so the
photometric loss sees a consistent mirrored world and the pose network learns left and right
turns in equal measure; the colour jitter changes only what the networks see, the loss compares
the original colours (Monodepth2's `color_aug`).

One difference from the authors: a flipped sample's principal point is mirrored too
(cx -> W - 1 - cx with integer pixel centres, see `continual_slam.geometry.projection`), which
makes the flipped triplet an exact image of the mirrored world; the authors keep K, which is
exact only for cx at the image centre.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import Tensor
from torchvision.transforms import functional as TF

from continual_slam.data.types import Triplet


@dataclass(frozen=True)
class AugmentedTriplet:
    """loss_input: the (possibly flipped) triplet the loss compares; network_input: the same
    with the colour jitter applied, the images the networks see."""

    loss_input: Triplet
    network_input: Triplet


@dataclass(frozen=True)
class TripletAugmentation:
    """Per-sample flip and colour jitter; the defaults are the authors' (and Monodepth2's).

    brightness, contrast, saturation: factors drawn from [1 - x, 1 + x]; hue: a shift drawn from
    [-hue, hue] (in turns, at most 0.5), as `torchvision.transforms.ColorJitter`; the four
    adjustments are applied in a random order.
    """

    flip_probability: float = 0.5
    colour_jitter_probability: float = 0.5
    brightness: float = 0.2
    contrast: float = 0.2
    saturation: float = 0.2
    hue: float = 0.1

    def __post_init__(self) -> None:
        for name in ("flip_probability", "colour_jitter_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"augmentation.{name} must be in [0, 1], got {value}")
        for name in ("brightness", "contrast", "saturation"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"augmentation.{name} must be in [0, 1), got {value}")
        if not 0.0 <= self.hue <= 0.5:
            raise ValueError(f"augmentation.hue must be in [0, 0.5], got {self.hue}")

    def __call__(self, triplet: Triplet, generator: torch.Generator) -> AugmentedTriplet:
        """Augment each sample of a batched triplet with draws from `generator` (CPU)."""
        flips = torch.rand(triplet.batch_size, generator=generator) < self.flip_probability
        jitters = torch.rand(triplet.batch_size, generator=generator) < (
            self.colour_jitter_probability
        )
        flipped = flip_samples(triplet, flips.to(triplet.target.device))
        if not bool(jitters.any()):
            return AugmentedTriplet(loss_input=flipped, network_input=flipped)
        frames = torch.stack([flipped.earlier, flipped.target, flipped.later], dim=1)
        jittered = frames.clone()
        for sample in torch.nonzero(jitters).flatten().tolist():
            jittered[sample] = self._jitter(frames[sample], generator)
        network_input = replace(
            flipped, earlier=jittered[:, 0], target=jittered[:, 1], later=jittered[:, 2]
        )
        return AugmentedTriplet(loss_input=flipped, network_input=network_input)

    def _jitter(self, frames: Tensor, generator: torch.Generator) -> Tensor:
        """One colour-jitter draw applied to (3, 3, H, W) frames in [0, 1]."""

        def uniform(low: float, high: float) -> float:
            return low + (high - low) * float(torch.rand((), generator=generator))

        adjustments = (
            TF.adjust_brightness,
            TF.adjust_contrast,
            TF.adjust_saturation,
            TF.adjust_hue,
        )
        factors = (
            uniform(1.0 - self.brightness, 1.0 + self.brightness),
            uniform(1.0 - self.contrast, 1.0 + self.contrast),
            uniform(1.0 - self.saturation, 1.0 + self.saturation),
            uniform(-self.hue, self.hue),
        )
        for index in torch.randperm(4, generator=generator).tolist():
            frames = adjustments[index](frames, factors[index])
        return frames


def flip_samples(triplet: Triplet, flips: Tensor) -> Triplet:
    """Mirror the samples where `flips` (B,) is true: images, mask and principal point."""
    if not bool(flips.any()):
        return triplet
    width = triplet.target.shape[-1]

    def mirror(images: Tensor | None) -> Tensor | None:
        if images is None:
            return None
        where = flips.view(-1, *([1] * (images.ndim - 1)))
        return torch.where(where, images.flip(-1), images)

    K = triplet.K.clone()
    K[flips, 0, 2] = (width - 1) - K[flips, 0, 2]
    return replace(
        triplet,
        earlier=mirror(triplet.earlier),
        target=mirror(triplet.target),
        later=mirror(triplet.later),
        K=K,
        valid_mask=mirror(triplet.valid_mask),
    )
