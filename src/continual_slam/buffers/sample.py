"""What a replay buffer holds: one online triplet, its images compressed, never a file path."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from continual_slam.data.types import Triplet


def encode_png(image: torch.Tensor) -> bytes:
    """(C, H, W) float in [0, 1] -> lossless PNG bytes of the uint8 image."""
    array = (image.detach().float().cpu().clamp(0, 1) * 255).round().to(torch.uint8)
    array = array.permute(1, 2, 0).numpy()
    if array.shape[2] == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(".png", array)
    if not ok:
        raise RuntimeError("PNG encoding of a replay image failed")
    return encoded.tobytes()


def decode_png(data: bytes) -> torch.Tensor:
    """PNG bytes -> (C, H, W) float in [0, 1]."""
    array = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if array is None:
        raise ValueError("replay image is not a valid PNG")
    if array.ndim == 2:
        array = array[..., None]
    else:
        array = cv2.cvtColor(array, cv2.COLOR_BGR2RGB)
    return torch.from_numpy(array).permute(2, 0, 1).float() / 255.0


@dataclass
class ReplaySample:
    """One stored triplet (t-2, t-1, t).

    images_png: PNG bytes of (earlier, target, later), uint8 RGB; K: (3, 3); distances_m: (2,);
    valid_mask_png: PNG of the target's (1, H, W) mask or None; features: (D,) descriptor for
    similarity-based policies or None; outputs: arrays of a network's predictions at storage
    time by name (DER++, `strategies.addons.der`) or None.
    """

    environment: str
    images_png: tuple[bytes, bytes, bytes]
    K: np.ndarray
    distances_m: np.ndarray
    valid_mask_png: bytes | None = None
    features: np.ndarray | None = None
    outputs: dict[str, np.ndarray] | None = None

    @classmethod
    def from_triplet(
        cls, triplet: Triplet, environment: str, features: torch.Tensor | None = None
    ) -> ReplaySample:
        if triplet.batch_size != 1:
            raise ValueError(f"a replay sample holds one triplet, got batch {triplet.batch_size}")
        mask = triplet.valid_mask
        return cls(
            environment=environment,
            images_png=tuple(
                encode_png(x[0]) for x in (triplet.earlier, triplet.target, triplet.later)
            ),
            K=triplet.K[0].detach().cpu().numpy().astype(np.float32),
            distances_m=triplet.distances_m[0].detach().cpu().numpy().astype(np.float32),
            valid_mask_png=None if mask is None else encode_png(mask[0]),
            features=None if features is None else features.detach().cpu().float().numpy(),
        )

    def to_triplet(self) -> Triplet:
        """Decode into a triplet with B = 1."""
        earlier, target, later = (decode_png(data)[None] for data in self.images_png)
        return Triplet(
            earlier=earlier,
            target=target,
            later=later,
            K=torch.from_numpy(self.K)[None],
            distances_m=torch.from_numpy(self.distances_m)[None],
            valid_mask=None
            if self.valid_mask_png is None
            else (decode_png(self.valid_mask_png)[None] > 0.5).float(),
        )

    @property
    def nbytes(self) -> int:
        """Bytes this sample occupies in storage (images, mask, arrays)."""
        total = sum(len(b) for b in self.images_png) + self.K.nbytes + self.distances_m.nbytes
        if self.valid_mask_png is not None:
            total += len(self.valid_mask_png)
        if self.features is not None:
            total += self.features.nbytes
        if self.outputs is not None:
            total += sum(array.nbytes for array in self.outputs.values())
        return total

    def to_dict(self) -> dict:
        """Plain types and tensors only, so `torch.load(weights_only=True)` reads it back."""
        return {
            "environment": self.environment,
            "images_png": list(self.images_png),
            "K": torch.from_numpy(self.K),
            "distances_m": torch.from_numpy(self.distances_m),
            "valid_mask_png": self.valid_mask_png,
            "features": None if self.features is None else torch.from_numpy(self.features),
            "outputs": None
            if self.outputs is None
            else {name: torch.from_numpy(a) for name, a in self.outputs.items()},
        }

    @classmethod
    def from_dict(cls, data: dict) -> ReplaySample:
        features, outputs = data.get("features"), data.get("outputs")
        return cls(
            environment=str(data["environment"]),
            images_png=tuple(bytes(b) for b in data["images_png"]),
            K=np.asarray(data["K"], np.float32),
            distances_m=np.asarray(data["distances_m"], np.float32),
            valid_mask_png=data.get("valid_mask_png"),
            features=None if features is None else np.asarray(features, np.float32),
            outputs=None
            if outputs is None
            else {name: np.asarray(a, np.float32) for name, a in outputs.items()},
        )
