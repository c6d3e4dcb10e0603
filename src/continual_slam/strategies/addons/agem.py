"""Averaged gradient episodic memory, A-GEM (Chaudhry et al. 2019), with the photometric loss.

The learner adapts on the online triplet alone; the replayed triplets of its batch (those a
replaying strategy such as `general` puts after the online one) only constrain the step. After
each backward pass the reference gradient g_ref of the self-supervised loss on the replayed
triplets is computed (one more forward and backward pass), and the online gradient g becomes
    g <- g - (g . g_ref / g_ref . g_ref) g_ref     where g . g_ref < 0,
so that, to first order, the step does not increase the loss on the replayed triplets; a
gradient that agrees with g_ref is kept. The dot products run over all adapting parameters
together. Without replayed triplets (the first scene) the gradient is left as it is.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon
from continual_slam.strategies.addons.ewc import trainable_parameters


def project_gradients(
    gradients: dict[str, Tensor], reference: dict[str, Tensor]
) -> dict[str, Tensor]:
    """A-GEM's projection of `gradients` (by name) against `reference`: unchanged when their
    dot product is >= 0, else minus its component along the reference."""
    dot = sum((gradients[n] * reference[n]).sum() for n in gradients)
    if dot >= 0:
        return gradients
    norm = sum((reference[n] * reference[n]).sum() for n in gradients)
    if norm == 0:
        return gradients
    scale = dot / norm
    return {n: gradients[n] - scale * reference[n] for n in gradients}


def _slice(batch: Triplet, start: int, stop: int | None = None) -> Triplet:
    return Triplet(
        earlier=batch.earlier[start:stop],
        target=batch.target[start:stop],
        later=batch.later[start:stop],
        K=batch.K[start:stop],
        distances_m=batch.distances_m[start:stop],
        valid_mask=None if batch.valid_mask is None else batch.valid_mask[start:stop],
    )


@ADDONS.register("agem")
class AGemAddon(StrategyAddon):
    """A-GEM (Chaudhry et al. 2019): online gradients projected not to raise the replay loss.
    loss: the self-supervised loss of the run (in Hydra: `loss: ${loss}`)."""

    def __init__(self, loss: SelfSupervisedLoss) -> None:
        self.loss = loss
        self._reference_batch: Triplet | None = None
        self.projections = 0  # steps whose gradient was projected, over the run

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        self._reference_batch = _slice(batch, 1) if batch.batch_size > 1 else None
        return _slice(batch, 0, 1)

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        if self._reference_batch is None:
            return gradients
        reference = self.reference_gradients(learner, self._reference_batch, list(gradients))
        projected = project_gradients(gradients, reference)
        self.projections += projected is not gradients
        return projected

    def reference_gradients(
        self, learner: Learner, batch: Triplet, names: list[str]
    ) -> dict[str, Tensor]:
        """The gradient of the self-supervised loss on `batch` for the parameters `names`."""
        parameters = trainable_parameters(learner)
        with torch.enable_grad():
            prediction = forward_triplet(learner.depth_net, learner.pose_net, self.loss, batch)
            gradients = torch.autograd.grad(
                prediction.terms.total, [parameters[n] for n in names], allow_unused=True
            )
        return {
            n: torch.zeros_like(parameters[n]) if g is None else g
            for n, g in zip(names, gradients, strict=True)
        }

    def state_dict(self) -> dict:
        return {"projections": self.projections}

    def load_state_dict(self, state: dict) -> None:
        self.projections = int(state["projections"])
