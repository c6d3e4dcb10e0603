"""A learner: a DepthNet + PoseNet pair and the optimiser that adapts it.

The unit every strategy updates and every LightningModule drives; it lives below both
(`continual_slam.strategies` and `continual_slam.lit` import it, not each other).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable

import torch
from torch import nn

from continual_slam.networks import DepthNet, PoseNet, set_requires_grad

OptimizerFactory = Callable[[Iterable[nn.Parameter]], torch.optim.Optimizer]


class Learner(nn.Module):
    """A DepthNet + PoseNet pair and, when it adapts, the optimiser over its trainable parameters.

    With freeze_encoders the encoders (and their batch-norm statistics) never change; the whole
    learner runs in eval mode during adaptation, so batch norm always uses running statistics.
    """

    def __init__(
        self,
        name: str,
        depth_net: DepthNet,
        pose_net: PoseNet,
        optimizer_factory: OptimizerFactory | None,
        freeze_encoders: bool = True,
    ) -> None:
        super().__init__()
        self.name = name
        self.depth_net = depth_net
        self.pose_net = pose_net
        if freeze_encoders:
            set_requires_grad(depth_net.encoder, False)
            set_requires_grad(pose_net.encoder, False)
        self.eval()
        trainable = [p for p in self.parameters() if p.requires_grad]
        self.optimizer = None if optimizer_factory is None else optimizer_factory(trainable)

    @property
    def adapts(self) -> bool:
        return self.optimizer is not None

    def train(self, mode: bool = True) -> Learner:
        # Online adaptation keeps batch norm on running statistics; Lightning calls train()
        # on the module at fit start, which must not switch that on.
        return super().train(False)

    def copy_weights_from(self, other: Learner) -> None:
        """Take the other learner's weights and start a fresh optimiser state."""
        self.load_state_dict(other.state_dict())
        if self.optimizer is not None:
            self.optimizer.state.clear()

    def learner_state(self) -> dict:
        return {
            "weights": self.state_dict(),
            "optimizer": None if self.optimizer is None else self.optimizer.state_dict(),
        }

    def load_learner_state(self, state: dict) -> None:
        self.load_state_dict(state["weights"], strict=True)
        if self.optimizer is not None:
            if state.get("optimizer") is None:
                raise ValueError(f"learner {self.name!r}: state has no optimiser to restore")
            # Optimizer.load_state_dict keeps the given moment tensors and then updates them in
            # place: copy, or the source state (and any other learner loaded from it) drifts.
            self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))


def clone_networks(
    depth_net: DepthNet, pose_net: PoseNet, share_encoders: bool = False
) -> tuple[DepthNet, PoseNet]:
    """Copies of both networks for a second learner: independent parameters, except that with
    `share_encoders` the copies use the originals' encoder modules themselves.

    Share only encoders that stay frozen in both: they never change, so one set of weights
    serves both learners in memory, and a saved state holding both stores it once (torch.save
    writes a storage shared by several tensors once).
    """
    return _copy(depth_net, share_encoders), _copy(pose_net, share_encoders)


def _copy(network: DepthNet | PoseNet, share_encoder: bool) -> DepthNet | PoseNet:
    # deepcopy reuses whatever its memo already maps: the encoder, when it is shared
    memo = {id(network.encoder): network.encoder} if share_encoder else {}
    return copy.deepcopy(network, memo)
