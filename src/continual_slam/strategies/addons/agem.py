"""Averaged gradient episodic memory, A-GEM (Chaudhry et al. 2019), with the photometric loss.

The learner adapts on the online triplet alone; the replayed triplets of its batch (those a
replaying strategy such as `general` puts after the online one) only constrain the step. In each
update cycle the reference gradient g_ref of the self-supervised loss on the replayed triplets
is taken from the same forward pass (its per-sample losses; one more backward pass), the loss
that is back-propagated becomes the online triplet's alone, and its gradient g becomes
    g <- g - (g . g_ref / g_ref . g_ref) g_ref     where g . g_ref < 0,
so that, to first order, a step along -g does not increase the loss on the replayed triplets
(the optimiser, Adam by default, steps on the projected gradient); a gradient that agrees with
g_ref is kept. The dot products run over all adapting parameters
together. Without replayed triplets (the first scene) nothing changes. With `project=False`
the learner still trains on the online triplet alone but its gradient is never projected: that
ablation separates the two things the add-on changes against plain replay.
"""

from __future__ import annotations

import torch
from torch import Tensor

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon, trainable_parameters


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


@ADDONS.register("agem")
class AGemAddon(StrategyAddon):
    """A-GEM (Chaudhry et al. 2019): online gradients projected not to raise the replay loss.
    project: false keeps the online-loss-only training and leaves the gradients alone (the
    ablation that separates A-GEM's two effects)."""

    batch_role = "replay_as_memory"

    def __init__(self, project: bool = True) -> None:
        self.project = project  # false: the ablation that trains on the online loss alone
        self._reference: dict[str, Tensor] | None = None
        self.projections = 0  # steps whose gradient was projected, over the run
        self.constrained_steps = 0  # steps with replayed triplets to constrain them

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        """Takes g_ref from the replayed samples' losses and returns what turns the batch's
        mean loss into the online triplet's: L_online - L_batch."""
        per_sample = prediction.terms.total_per_sample
        self._reference = None
        if batch.batch_size < 2:
            return per_sample.new_zeros(())
        if not self.project:  # the online triplet's loss alone, no reference gradient
            return per_sample[0] - prediction.terms.total
        parameters = trainable_parameters(learner)
        replay_gradients = torch.autograd.grad(
            per_sample[1:].mean(), list(parameters.values()), retain_graph=True, allow_unused=True
        )
        self._reference = {
            n: torch.zeros_like(p) if g is None else g
            for (n, p), g in zip(parameters.items(), replay_gradients, strict=True)
        }
        return per_sample[0] - prediction.terms.total

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        if self._reference is None:
            return gradients
        reference = {n: self._reference[n] for n in gradients}
        self._reference = None
        projected = project_gradients(gradients, reference)
        self.projections += projected is not gradients
        self.constrained_steps += 1
        return projected

    def counters(self) -> dict[str, int]:
        return {"projected_steps": self.projections, "constrained_steps": self.constrained_steps}

    def state_dict(self) -> dict:
        return {"projections": self.projections, "constrained_steps": self.constrained_steps}

    def load_state_dict(self, state: dict) -> None:
        self.projections = int(state["projections"])
        self.constrained_steps = int(state.get("constrained_steps", 0))
