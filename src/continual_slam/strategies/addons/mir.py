"""Maximally interfered retrieval, MIR (Aljundi et al. 2019), as the replay's sampling rule.

A replaying strategy draws one stored triplet of every earlier environment uniformly. With MIR,
`candidates` distinct stored triplets of each earlier environment (all where fewer are stored)
are drawn instead, without replacement, and the one whose
self-supervised loss a virtual step on the online triplet raises most is replayed:
    theta_v = theta - lr * grad L_online(theta),
    score(c) = L_c(theta_v) - L_c(theta),
one forward and backward pass on the online triplet and two forward passes over the candidates
per frame. The virtual step is taken on a copy of the networks, in float64 by default
(`score_dtype`), since a score is a small difference of two nearly equal losses; the learner is
never modified. The draws use the add-on's own random generator (saved in its state), so the
strategy's buffer is only read.
"""

from __future__ import annotations

import copy
from typing import Literal

import torch
from torch import Tensor, nn

from continual_slam.buffers import ReplayBuffer
from continual_slam.data.resize import resize_triplet
from continual_slam.data.types import Triplet, collate_triplets
from continual_slam.learning import Learner, forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon, trainable_parameters


class ScoringCopy:
    """A learner's networks and a loss in `dtype`, kept from frame to frame: `refreshed` copies
    the learner's current weights into it in place, so a frame allocates no new networks (the
    copy is rebuilt only on its first use or when the learner changed device)."""

    def __init__(self, dtype: torch.dtype) -> None:
        self.dtype = dtype
        self.networks: nn.ModuleDict | None = None
        self.loss: SelfSupervisedLoss | None = None

    def refreshed(
        self, learner: Learner, loss: SelfSupervisedLoss
    ) -> tuple[nn.ModuleDict, SelfSupervisedLoss]:
        source = nn.ModuleDict({"depth_net": learner.depth_net, "pose_net": learner.pose_net})
        device = next(source.parameters()).device
        if self.networks is None or next(self.networks.parameters()).device != device:
            self.networks = copy.deepcopy(source).to(self.dtype)
            self.loss = copy.deepcopy(loss).to(self.dtype)
            return self.networks, self.loss
        with torch.no_grad():
            for mine, theirs in zip(
                self.networks.state_dict().values(), source.state_dict().values(), strict=True
            ):
                mine.copy_(theirs)
        return self.networks, self.loss


def interference_scores(
    learner: Learner,
    loss: SelfSupervisedLoss,
    online: Triplet,
    candidates: Triplet,
    virtual_lr: float,
    score_dtype: torch.dtype = torch.float64,
    noise_seed: int = 0,
    scoring: ScoringCopy | None = None,
) -> Tensor:
    """(N,) for N candidate triplets: their loss after a virtual gradient step of size
    `virtual_lr` on the online triplet's loss minus their loss before it.

    The gradient is the learner's own (float32); the step and both candidate losses are computed
    on a copy of the networks in `score_dtype`. A score is the small difference of two nearly
    equal losses: in float32 rounding puts tens of percent of error on the small ones at
    virtual_lr = 1e-4, in float64 it is negligible. Every forward draws the auto-mask's
    tie-breaking noise from a generator seeded with `noise_seed`, so the losses before and after
    the step see the same noise (different noise flips tied pixels and swamps the score) and the
    global random state is not touched. The learner is never modified. `scoring`: the copy to
    reuse (MirAddon keeps one; its dtype is used), else a new one in `score_dtype`."""
    parameters = trainable_parameters(learner)

    def noise() -> torch.Generator:
        return torch.Generator().manual_seed(noise_seed)

    with torch.enable_grad():
        online_loss = forward_triplet(
            learner.depth_net, learner.pose_net, loss, online, generator=noise()
        )
        gradients = torch.autograd.grad(
            online_loss.terms.total, list(parameters.values()), allow_unused=True
        )
    scoring = scoring or ScoringCopy(score_dtype)
    networks, scoring_loss = scoring.refreshed(learner, loss)
    score_dtype = scoring.dtype
    scored = candidates.with_dtype(score_dtype)
    copied = dict(networks.named_parameters())
    with torch.no_grad():
        before = forward_triplet(
            networks["depth_net"], networks["pose_net"], scoring_loss, scored, generator=noise()
        )
        for name, gradient in zip(parameters, gradients, strict=True):
            if gradient is not None:
                copied[name].sub_(virtual_lr * gradient.to(score_dtype))
        after = forward_triplet(
            networks["depth_net"], networks["pose_net"], scoring_loss, scored, generator=noise()
        )
    return (after.terms.total_per_sample - before.terms.total_per_sample).float()


SCORE_DTYPES = {"float64": torch.float64, "float32": torch.float32}


@ADDONS.register("mir")
class MirAddon(StrategyAddon):
    """MIR (Aljundi et al. 2019): replay the stored triplets a virtual step would hurt most.
    loss: the online updates' self-supervised loss (from a config, the adapter passes it);
    candidates: drawn per earlier environment; virtual_lr: the virtual step's size;
    score_dtype: "float64" (exact enough) or "float32" (about three times cheaper candidate
    forwards on a CPU, tens of percent of rounding on the small scores); seed: of the draws. It
    reads the replay buffer of the strategy it is attached to."""

    batch_role = "replaces_replay"

    def __init__(
        self,
        loss: SelfSupervisedLoss,
        candidates: int = 3,
        virtual_lr: float = 1e-4,
        score_dtype: Literal["float64", "float32"] = "float64",
        seed: int = 0,
    ) -> None:
        if candidates < 1 or virtual_lr <= 0:
            raise ValueError("candidates must be >= 1 and virtual_lr > 0")
        if score_dtype not in SCORE_DTYPES:
            raise ValueError(
                f"mir score_dtype must be one of {sorted(SCORE_DTYPES)}, got {score_dtype!r}"
            )
        self.scoring = ScoringCopy(SCORE_DTYPES[score_dtype])  # reused frame after frame
        self.loss = loss
        self.candidates = candidates
        self.virtual_lr = virtual_lr
        self.generator = torch.Generator().manual_seed(seed)
        self.buffer: ReplayBuffer | None = None

    def on_attach(self, strategy, learner: Learner) -> None:
        if strategy.buffer is None:
            raise ValueError(f"mir replays: {type(strategy).__name__} has no replay buffer")
        self.buffer = strategy.buffer

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        """The online triplet and, per earlier environment, its most interfered candidate (in
        place of the strategy's uniform draws after index 0)."""
        earlier = [e for e in self.buffer.environments() if e != self.scene.environment]
        if not earlier:
            return batch
        height, width = online.target.shape[-2:]
        device = online.target.device
        drawn = [  # distinct candidates, as the MIR authors draw them
            [
                resize_triplet(sample.to_triplet(), height, width).to(device)
                for sample in self.buffer.sample(
                    self.candidates, environment, self.generator, replacement=False
                )
            ]
            for environment in earlier
        ]
        triplets = [triplet for per_environment in drawn for triplet in per_environment]
        noise_seed = int(torch.randint(2**62, (1,), generator=self.generator))
        scores = interference_scores(
            learner,
            self.loss,
            online,
            collate_triplets(triplets),
            self.virtual_lr,
            noise_seed=noise_seed,
            scoring=self.scoring,
        ).split([len(per_environment) for per_environment in drawn])
        chosen = [
            per_environment[int(score.argmax())]
            for per_environment, score in zip(drawn, scores, strict=True)
        ]
        return collate_triplets([online, *chosen])

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["generator"])
