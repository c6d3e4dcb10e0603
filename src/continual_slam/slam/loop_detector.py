"""Place recognition for loop closure: global image descriptors and a similarity search.

LoopNet is the paper's frozen MobileNetV3-small (ImageNet weights from a local file; nothing is
downloaded). Without weights, the depth encoder's pooled features stand in
(:func:`pooled_encoder_descriptor`). A descriptor maps images (B, 3, H, W) in [0, 1] to
L2-normalised vectors (B, D); :class:`LoopDetector` keeps one per used frame of the scene and
proposes the most similar earlier frame when the cosine similarity reaches a threshold.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
import torchvision
from torch import Tensor, nn

from continual_slam.networks.state_dicts import load_state_dict_strict, read_state_dict
from continual_slam.slam.base import check_settings, check_state

log = logging.getLogger(__name__)

Descriptor = Callable[[Tensor], Tensor]
"""(B, 3, H, W) RGB in [0, 1] -> (B, D) L2-normalised place descriptors."""

_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


class LoopNet(nn.Module):
    """Frozen MobileNetV3-small (torchvision): features after the global pool, 576-d, unit norm.

    weights_path: a torchvision ``mobilenet_v3_small`` state dict (the ImageNet file torchvision
    itself downloads, e.g. ``mobilenet_v3_small-047dcff4.pth``), loaded strictly; None keeps the
    random initialisation, whose features tell places apart only when the images are nearly
    identical (tests). The network stays in eval mode and takes no gradients.
    """

    feature_dim = 576

    def __init__(self, weights_path: str | Path | None = None) -> None:
        super().__init__()
        model = torchvision.models.mobilenet_v3_small(weights=None)
        if weights_path is not None:
            path = Path(weights_path).expanduser()
            load_state_dict_strict(model, read_state_dict(path), str(path))
        self.features = model.features
        self.pool = model.avgpool
        self.register_buffer(
            "mean", torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False
        )
        self.register_buffer("std", torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True) -> LoopNet:
        """Always eval: batch norm keeps the ImageNet statistics."""
        return super().train(False)

    @torch.no_grad()
    def forward(self, image: Tensor) -> Tensor:
        """(B, 3, H, W) in [0, 1] -> (B, 576) unit-norm descriptors."""
        x = (image - self.mean) / self.std
        return F.normalize(self.pool(self.features(x)).flatten(1), dim=1)


def pooled_encoder_descriptor(depth_net: nn.Module) -> Descriptor:
    """Descriptor from the depth encoder's last feature map (stride 32), spatially averaged and
    L2-normalised: (B, 3, H, W) -> (B, 512). In deployment the encoder is frozen, so a scene's
    descriptors stay comparable."""

    @torch.no_grad()
    def describe(image: Tensor) -> Tensor:
        return F.normalize(depth_net.encode(image)[-1].mean(dim=(2, 3)), dim=1)

    return describe


@dataclass
class LoopCandidate:
    """A proposed loop: the later (current) frame's node, the earlier node most similar to it,
    and their cosine similarity."""

    key_earlier: int
    key_later: int
    similarity: float


class LoopDetector:
    """The scene's descriptor memory and the cosine-similarity search over it.

    Every used frame adds one descriptor (its key is its position in the scene, as in the pose
    graph). The search runs on every ``search_every``-th frame and looks at the frames older than
    the ``exclude_recent`` ones just before the current frame (consecutive frames look alike
    without closing a loop); the best match is proposed when its similarity is at least
    ``similarity_threshold``. For ``cooldown`` frames after an accepted loop no search runs, so
    one revisit does not add a loop edge per frame. The defaults are the authors' (conf/slam/
    gtsam.yaml restates them so they can be overridden by name).
    """

    def __init__(
        self,
        similarity_threshold: float = 0.99,
        exclude_recent: int = 250,
        search_every: int = 5,
        cooldown: int = 150,
    ) -> None:
        if not -1.0 <= similarity_threshold <= 1.0:
            raise ValueError(f"similarity_threshold must be in [-1, 1], got {similarity_threshold}")
        if exclude_recent < 0 or cooldown < 0 or search_every < 1:
            raise ValueError("exclude_recent and cooldown must be >= 0, search_every >= 1")
        self.similarity_threshold = similarity_threshold
        self.exclude_recent = exclude_recent
        self.search_every = search_every
        self.cooldown = cooldown
        self.reset()

    def reset(self) -> None:
        self._memory: Tensor | None = None  # (capacity, D), rows [0, len) in use
        self._count = 0
        self._last_accepted: int | None = None

    def __len__(self) -> int:
        return self._count

    def _store(self, descriptor: Tensor) -> None:
        if self._memory is None:
            self._memory = descriptor.new_zeros(256, descriptor.numel())
        elif self._count == len(self._memory):  # doubling keeps appending amortised O(D)
            self._memory = torch.cat([self._memory, torch.zeros_like(self._memory)])
        self._memory[self._count] = descriptor
        self._count += 1

    def add(self, descriptor: Tensor) -> LoopCandidate | None:
        """Store the current frame's descriptor (D,) and return a loop candidate or None.

        A non-finite descriptor is stored as zeros: it never matches and never proposes.
        """
        descriptor = descriptor.detach().flatten().float().cpu()
        finite = bool(torch.isfinite(descriptor).all())
        key = self._count
        self._store(F.normalize(descriptor, dim=0) if finite else torch.zeros_like(descriptor))
        searchable = key - self.exclude_recent
        cooling = self._last_accepted is not None and key - self._last_accepted < self.cooldown
        if not finite or searchable <= 0 or key % self.search_every or cooling:
            return None
        similarity = self._memory[:searchable] @ self._memory[key]
        best = int(torch.argmax(similarity))
        if float(similarity[best]) < self.similarity_threshold:
            return None
        return LoopCandidate(key_earlier=best, key_later=key, similarity=float(similarity[best]))

    def accepted(self, candidate: LoopCandidate) -> None:
        """Tell the detector a candidate entered the graph (starts the cooldown)."""
        self._last_accepted = candidate.key_later

    def _settings(self) -> dict:
        return {
            "similarity_threshold": self.similarity_threshold,
            "exclude_recent": self.exclude_recent,
            "search_every": self.search_every,
            "cooldown": self.cooldown,
        }

    def state_dict(self) -> dict:
        """The settings, the stored descriptors (N, D) float32 (None before the first), the
        memory's capacity (so the search runs on the same buffer) and the cooldown's start."""
        return {
            "type": type(self).__name__,
            "settings": self._settings(),
            "memory": None if self._memory is None else self._memory[: self._count].clone(),
            "capacity": 0 if self._memory is None else len(self._memory),
            "last_accepted": self._last_accepted,
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, type(self).__name__, ("settings", "memory", "capacity", "last_accepted"))
        check_settings(type(self).__name__, state["settings"], self._settings())
        memory, capacity = state["memory"], int(state["capacity"])
        if memory is not None and not (memory.ndim == 2 and len(memory) <= capacity):
            raise ValueError(
                f"loop detector state: memory {tuple(memory.shape)} in a capacity of {capacity}"
            )
        self.reset()
        if memory is not None:
            self._memory = memory.new_zeros(capacity, memory.shape[1])
            self._memory[: len(memory)] = memory
            self._count = len(memory)
        self._last_accepted = state["last_accepted"]


def build_descriptor(loopnet: LoopNet | None, depth_net: nn.Module) -> Descriptor:
    """LoopNet when it has weights, else the depth encoder's pooled features (with a warning)."""
    if loopnet is not None:
        return loopnet
    log.warning(
        "no LoopNet weights given (slam.loopnet_weights_path): loop detection uses the depth "
        "encoder's pooled features instead of ImageNet MobileNetV3-small"
    )
    return pooled_encoder_descriptor(depth_net)
