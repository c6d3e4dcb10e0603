"""Typed samples that flow from datasets into the networks and losses."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import torch
from torch import Tensor


@dataclass
class Frame:
    """One camera frame of a scene.

    image: (3, H, W) RGB in [0, 1]; K: (3, 3) intrinsics for this image size;
    valid_mask: (1, H, W) with 1 where pixels may enter the photometric loss (e.g. static scene),
    or None when every pixel may.
    """

    image: Tensor
    K: Tensor
    timestamp_s: float
    speed_mps: float
    index: int
    valid_mask: Tensor | None = None

    def to_dict(self) -> dict:
        """Plain values (tensors, numbers) for checkpoints loadable with weights_only=True."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to(self, device: torch.device | str) -> Frame:
        """The frame with its tensors on `device` (itself where they are there already)."""
        if self.image.device == torch.device(device):
            return self
        moved = {
            name: value.to(device)
            for name in ("image", "K", "valid_mask")
            if (value := getattr(self, name)) is not None
        }
        return replace(self, **moved)

    @classmethod
    def from_dict(cls, values: dict) -> Frame:
        missing = {f.name for f in fields(cls)} - set(values)
        if missing:
            raise ValueError(f"a saved frame lacks {', '.join(sorted(missing))}")
        return cls(**{f.name: values[f.name] for f in fields(cls)})


@dataclass
class Triplet:
    """Frames (t-2, t-1, t) for one self-supervised update; batched along dim 0.

    The target of the photometric loss is t-1 (its depth is predicted); t-2 and t are sources.
    earlier, target, later: (B, 3, H, W); K: (B, 3, 3); distances_m: (B, 2) driven between
    (t-2, t-1) and (t-1, t), from the speed readings (the velocity loss's supervision);
    valid_mask: (B, 1, H, W) for the target or None.
    """

    earlier: Tensor
    target: Tensor
    later: Tensor
    K: Tensor
    distances_m: Tensor
    valid_mask: Tensor | None = None

    @classmethod
    def from_frames(
        cls,
        earlier: Frame,
        target: Frame,
        later: Frame,
        distances_m: tuple[float, float] | None = None,
    ) -> Triplet:
        """A triplet with B = 1 from three frames of one scene.

        distances_m defaults to the trapezoid rule over the two intervals, which is exact for
        consecutive frames; a caller that skipped frames passes the distance it integrated.
        """
        if distances_m is None:
            distances_m = (driven_distance_m(earlier, target), driven_distance_m(target, later))
        mask = target.valid_mask
        return cls(
            earlier=earlier.image[None],
            target=target.image[None],
            later=later.image[None],
            K=target.K[None],
            distances_m=torch.tensor([distances_m], dtype=torch.float32),
            valid_mask=None if mask is None else mask[None],
        )

    @property
    def batch_size(self) -> int:
        return self.target.shape[0]

    def with_dtype(self, dtype: torch.dtype) -> Triplet:
        """The triplet with its floating-point tensors in `dtype` (a boolean mask as it is)."""
        converted = {
            f.name: value.to(dtype)
            for f in fields(self)
            if (value := getattr(self, f.name)) is not None and value.is_floating_point()
        }
        return replace(self, **converted)

    def to(self, device: torch.device | str) -> Triplet:
        moved = {
            f.name: getattr(self, f.name).to(device)
            for f in fields(self)
            if getattr(self, f.name) is not None
        }
        return replace(self, **moved)


def driven_distance_m(first: Frame, second: Frame) -> float:
    """Distance driven between two frames: mean absolute speed times elapsed time."""
    mean_speed_mps = 0.5 * (abs(first.speed_mps) + abs(second.speed_mps))
    return mean_speed_mps * abs(second.timestamp_s - first.timestamp_s)


def collate_triplets(triplets: list[Triplet]) -> Triplet:
    """Concatenate triplets along the batch dimension (their images must share one size)."""
    if not triplets:
        raise ValueError("cannot collate an empty list of triplets")
    masks = [t.valid_mask for t in triplets]
    if any(m is None for m in masks) and not all(m is None for m in masks):
        masks = [
            torch.ones_like(t.target[:, :1]) if m is None else m
            for t, m in zip(triplets, masks, strict=True)
        ]
    return Triplet(
        earlier=torch.cat([t.earlier for t in triplets]),
        target=torch.cat([t.target for t in triplets]),
        later=torch.cat([t.later for t in triplets]),
        K=torch.cat([t.K for t in triplets]),
        distances_m=torch.cat([t.distances_m for t in triplets]),
        valid_mask=None if masks[0] is None else torch.cat(masks),
    )
