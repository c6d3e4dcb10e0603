"""Maximally interfered retrieval, MIR (Aljundi et al. 2019), as the replay's sampling rule.

A replaying strategy draws one stored triplet of every earlier environment uniformly. With MIR,
`candidates` distinct stored triplets of each earlier environment (all where fewer are stored)
are drawn instead, without replacement, and the one whose
self-supervised loss a virtual step on the online triplet raises most is replayed:
    theta_v = theta - lr * grad L_online(theta),
    score(c) = L_c(theta_v) - L_c(theta),
one forward and backward pass on the online triplet and two forward passes over the candidates
per frame; the weights are restored exactly after the virtual step. The draws use the add-on's
own random generator (saved in its state), so the strategy's buffer is only read.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.buffers import ReplayBuffer
from continual_slam.data.resize import resize_triplet
from continual_slam.data.types import Triplet, collate_triplets
from continual_slam.learning import Learner, forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon, trainable_parameters


def interference_scores(
    learner: Learner,
    loss: SelfSupervisedLoss,
    online: Triplet,
    candidates: Triplet,
    virtual_lr: float,
) -> Tensor:
    """(N,) for N candidate triplets: their loss after a virtual gradient step of size
    `virtual_lr` on the online triplet's loss minus their loss before it. The learner's weights
    are the same (bit for bit) afterwards."""
    parameters = trainable_parameters(learner)
    with torch.enable_grad():
        online_loss = forward_triplet(learner.depth_net, learner.pose_net, loss, online)
        gradients = torch.autograd.grad(
            online_loss.terms.total, list(parameters.values()), allow_unused=True
        )
    with torch.no_grad():
        before = forward_triplet(learner.depth_net, learner.pose_net, loss, candidates)
        saved = {name: p.detach().clone() for name, p in parameters.items()}
        try:
            for parameter, gradient in zip(parameters.values(), gradients, strict=True):
                if gradient is not None:
                    parameter.sub_(virtual_lr * gradient)
            after = forward_triplet(learner.depth_net, learner.pose_net, loss, candidates)
        finally:
            for name, parameter in parameters.items():
                parameter.copy_(saved[name])
    return after.terms.total_per_sample - before.terms.total_per_sample


@ADDONS.register("mir")
class MirAddon(StrategyAddon):
    """MIR (Aljundi et al. 2019): replay the stored triplets a virtual step would hurt most.
    loss: the online updates' self-supervised loss (from a config, the adapter passes it);
    candidates: drawn per earlier environment; virtual_lr: the virtual step's size; seed: of
    the draws. It reads the replay buffer of the strategy it is attached to."""

    batch_role = "replaces_replay"

    def __init__(
        self,
        loss: SelfSupervisedLoss,
        candidates: int = 3,
        virtual_lr: float = 1e-4,
        seed: int = 0,
    ) -> None:
        if candidates < 1 or virtual_lr <= 0:
            raise ValueError("candidates must be >= 1 and virtual_lr > 0")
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
        scores = interference_scores(
            learner, self.loss, online, collate_triplets(triplets), self.virtual_lr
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
