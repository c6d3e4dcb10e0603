"""The fast online step: reuse of what cannot change during a frame's update cycles.

With frozen encoders (and batch norm on running statistics) the encoder features of an image
are a function of the image alone, and the identity (unwarped) reprojection errors of a triplet
do not depend on any weight. The naive step, as the authors run it, recomputes both in every
update cycle, for every network. :class:`FrozenFeatureCache` computes them once instead:

- every learner's encoder features of its batch once per frame, for all update cycles (replay
  samples included: the batch is fixed for the frame);
- for a batch that is the online triplet alone (the expert), the pose features of the pair
  (t-1, t), kept for the next triplet, whose earlier pair it is;
- the online triplet's features, shared by learners whose frozen encoders hold identical weights
  (checked by comparing every parameter and buffer whenever any encoder's weights may have
  changed, i.e. at each scene start; never assumed);
- the identity reprojection errors once per triplet instead of once per cycle.

Each reused tensor comes from the same call, on the same batch, that the naive step makes, so
the results are the naive step's bit for bit (the auto-mask's tie-breaking noise is still drawn
inside the loss, in the same order). That is why a replay-mixed batch is encoded whole: oneDNN
rounds a one-sample convolution differently from a batched one (last-bit differences, about
5e-6 on the features), and Adam's first steps, which move every weight by about the learning
rate whatever the gradient's size, turn a sign flip of a near-zero gradient into a 1e-4
difference. `FastPathOptions.split_replay` trades that for two fewer encoder passes per frame.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields, replace
from itertools import chain

import torch
from torch import Tensor, nn

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletFeatures
from continual_slam.losses import SelfSupervisedLoss, identity_reprojection_errors
from continual_slam.networks import DepthNet, PoseNet, is_frozen

#: (t-2, t-1, t): the scene's frame indices of the online triplet
FrameIndices = tuple[int, int, int]


@dataclass(frozen=True)
class FastPathOptions:
    """Which reuses the online step makes; the defaults give the naive step's results bit for
    bit (see the module docstring), all off is the naive step.

    encoder_features: frozen-encoder features once per frame instead of once per update cycle.
    across_triplets: the online pair (t-1, t)'s pose features kept for the next triplet.
    share_between_learners: learners with identical frozen encoders share the cached online
        features (without split_replay: learners whose batch is the online triplet alone).
    identity_errors: identity reprojection errors once per triplet instead of once per cycle.
    split_replay: replay-mixed batches take their online sample from the cache too (so expert
        and generalizer share it) and encode only the replay samples; off by default, as it is
        exact only up to rounding (see the module docstring).
    channels_last: the learners' networks in channels-last memory format (faster convolutions
        on CPU; the same arithmetic, summed in another order).
    """

    encoder_features: bool = True
    across_triplets: bool = True
    share_between_learners: bool = True
    identity_errors: bool = True
    split_replay: bool = False
    channels_last: bool = False

    def __post_init__(self) -> None:
        needs = ("across_triplets", "share_between_learners", "split_replay")
        if not self.encoder_features and any(getattr(self, name) for name in needs):
            raise ValueError(f"{', '.join(needs)} need encoder_features")

    @classmethod
    def from_adaptation(cls, options: AdaptationOptions) -> FastPathOptions:
        """The reuses `options` ask for: the exact ones (options.fast_path), with split_replay
        and channels_last on request, or none (the naive step)."""
        if not options.fast_path:
            return cls.naive()
        return cls(split_replay=options.split_replay, channels_last=options.channels_last)

    @classmethod
    def naive(cls) -> FastPathOptions:
        """Everything recomputed in every cycle, as the authors do."""
        return cls(False, False, False, False, False, False)

    @property
    def caches(self) -> bool:
        """Whether anything is computed once and reused (the memory format aside)."""
        return self.encoder_features or self.identity_errors


def same_weights(a: nn.Module, b: nn.Module) -> bool:
    """True when the two modules hold bit-identical parameters and buffers under equal names."""
    state_a, state_b = a.state_dict(), b.state_dict()
    return state_a.keys() == state_b.keys() and all(
        state_a[k].shape == state_b[k].shape and torch.equal(state_a[k], state_b[k])
        for k in state_a
    )


def _weights_token(module: nn.Module) -> tuple:
    """Changes whenever a parameter or buffer is replaced or written in place (autograd's
    version counter, which load_state_dict, copy_ and optimiser steps all bump)."""
    return tuple((t.data_ptr(), t._version) for t in chain(module.parameters(), module.buffers()))


def _tail(triplet: Triplet, start: int) -> Triplet:
    """The samples from `start` on."""
    return replace(
        triplet,
        **{
            f.name: getattr(triplet, f.name)[start:]
            for f in fields(triplet)
            if getattr(triplet, f.name) is not None
        },
    )


def _starts_with(batch: Triplet, online: Triplet) -> bool:
    """Whether the batch's first samples are the online triplet's images (prepare_batch's
    contract, checked rather than trusted)."""
    if batch is online:
        return True
    n = online.batch_size
    return batch.batch_size >= n and all(
        torch.equal(getattr(batch, name)[:n], getattr(online, name))
        for name in ("earlier", "target", "later")
    )


def _cat(parts: list) -> Tensor | list[Tensor]:
    """Concatenate tensors, or lists of per-level tensors, along the batch axis."""
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], Tensor):
        return torch.cat(parts)
    return [torch.cat(level) for level in zip(*parts, strict=True)]


#: TripletFeatures field of each online pair -> positions of its frames in the triplet
_PAIRS = {"pose_earlier_target": (0, 1), "pose_target_later": (1, 2)}


@torch.no_grad()
def _encode_target(triplet: Triplet, depth_net: DepthNet) -> list[Tensor]:
    """Five depth-encoder maps of the targets, (B, C_s, H_s, W_s), finest first."""
    return depth_net.encode(triplet.target)


@torch.no_grad()
def _encode_pair(triplet: Triplet, pose_net: PoseNet, name: str) -> Tensor:
    """The pose encoder's coarsest map (B, 512, h, w) of one pair: all the decoder reads."""
    if name == "pose_earlier_target":
        return pose_net.encode(triplet.earlier, triplet.target)[-1]
    return pose_net.encode(triplet.target, triplet.later)[-1]


@torch.no_grad()
def _identity(triplet: Triplet, ssim_weight: float) -> Tensor:
    """(B, 2, H, W) identity reprojection errors of the sources (earlier, later)."""
    return identity_reprojection_errors(
        triplet.target, [triplet.earlier, triplet.later], ssim_weight
    )


class FrozenFeatureCache:
    """Per-scene store of frozen-encoder features and identity errors for the online step.

    Entries are keyed by the scene's frame indices and by an encoder group (encoders verified
    to hold identical weights). The module calls `clear` at scene start and `start_frame` before
    each frame's updates, which bounds what is held to one window and regroups the encoders,
    dropping every feature, when any encoder's weights may have changed since the last frame.
    """

    def __init__(self, loss: SelfSupervisedLoss, options: FastPathOptions) -> None:
        self.loss = loss
        self.options = options
        self._entries: dict[tuple, Tensor | list[Tensor]] = {}
        self._groups: dict[int, tuple[nn.Module, tuple, int]] = {}  # id -> module, token, group

    def clear(self) -> None:
        self._entries.clear()
        self._groups.clear()

    def start_frame(self, frames: FrameIndices, learners: Iterable[Learner]) -> None:
        """Before a frame's updates: keep only the pose features of pairs inside the window
        `frames` (each used frame is a target once, so depth features and identity errors never
        outlive their frame) and regroup the frozen encoders if any weights may have changed."""
        keep = set(frames) if self.options.across_triplets else set()
        self._entries = {
            key: value
            for key, value in self._entries.items()
            if key[0] == "pose" and set(key[2:]) <= keep
        }
        encoders = {
            id(encoder): encoder
            for learner in learners
            for encoder in (learner.depth_net.encoder, learner.pose_net.encoder)
            if is_frozen(encoder)
        }
        if self.options.encoder_features and not self._groups_current(list(encoders.values())):
            self._regroup(list(encoders.values()))

    def features(
        self, learner: Learner, batch: Triplet, online: Triplet, frames: FrameIndices
    ) -> TripletFeatures:
        """What `forward_triplet` may reuse for this learner's batch in all of the frame's cycles.

        A batch that is the online triplet alone is served from the cache (computed by the first
        learner that needs it, kept for the next triplet where it overlaps). A replay-mixed batch
        is encoded whole, in the very call the naive step makes, so that its features are
        bit-identical to the naive step's; with split_replay its online sample is served from
        the cache and only the replay samples are encoded. A part stays None, to be recomputed
        in every cycle, when its encoder is not frozen.
        """
        if batch.batch_size == online.batch_size and _starts_with(batch, online):
            cached, fresh = True, None
        elif self.options.split_replay and _starts_with(batch, online):
            cached, fresh = True, _tail(batch, online.batch_size)
        else:
            cached, fresh = False, batch
        result = TripletFeatures()
        depth_net, pose_net = learner.depth_net, learner.pose_net
        if self.options.encoder_features and is_frozen(depth_net.encoder):
            key = ("depth", self._group_of(depth_net.encoder), frames[1])
            result.depth = self._batch(key, cached, online, fresh, _encode_target, depth_net)
        if self.options.encoder_features and is_frozen(pose_net.encoder):
            group = self._group_of(pose_net.encoder)
            for name, (first, second) in _PAIRS.items():
                key = ("pose", group, frames[first], frames[second])
                value = self._batch(key, cached, online, fresh, _encode_pair, pose_net, name)
                setattr(result, name, value)
        if self.options.identity_errors and self.loss.automask:
            key = ("identity", None, *frames)
            result.identity_errors = self._batch(
                key, cached, online, fresh, _identity, self.loss.ssim_weight
            )
        return result

    def _batch(
        self,
        key: tuple,
        cached: bool,
        online: Triplet,
        fresh: Triplet | None,
        compute: Callable,
        *args,
    ):
        """compute(triplet, *args) of the batch: the online part from the cache entry `key`
        when `cached`, then that of the `fresh` samples."""
        parts = []
        if cached:
            if key not in self._entries:
                self._entries[key] = compute(online, *args)
            parts.append(self._entries[key])
        if fresh is not None:
            parts.append(compute(fresh, *args))
        return _cat(parts)

    # --- encoder groups -----------------------------------------------------------------------
    def _groups_current(self, encoders: list[nn.Module]) -> bool:
        return len(encoders) == len(self._groups) and all(
            id(e) in self._groups and self._groups[id(e)][1] == _weights_token(e) for e in encoders
        )

    def _regroup(self, encoders: list[nn.Module]) -> None:
        """Give encoders with identical weights one group; features computed under the earlier
        grouping, with weights that may have changed since, are dropped."""
        self._entries.clear()
        self._groups.clear()
        representatives: list[nn.Module] = []
        for encoder in encoders:
            group = next(
                (
                    g
                    for g, rep in enumerate(representatives)
                    if self.options.share_between_learners and same_weights(rep, encoder)
                ),
                None,
            )
            if group is None:
                group = len(representatives)
                representatives.append(encoder)
            self._groups[id(encoder)] = (encoder, _weights_token(encoder), group)

    def _group_of(self, encoder: nn.Module) -> int:
        return self._groups[id(encoder)][2]
