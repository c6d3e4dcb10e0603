"""Adaptive update cycles: a learner's cycles on a frame stop once its loss stopped improving.

Each cycle is a forward pass at the current weights, then a backward pass and an optimiser step.
With the rule, the forward pass of cycle k (k >= 1) also measures what the step before it
achieved; when

    (loss_{k-1} - loss_k) / |loss_{k-1}|  <  min_relative_decrease,

after at least `min_cycles` steps, the learner stops there without a backward pass. Its pose,
depth and last loss are those of that last forward pass, so a learner takes between min_cycles
and update_cycles steps and update_cycles forward passes at most. Where the scene is familiar
the loss flattens after a step or two; where it is new the learner keeps its c cycles.
"""

from __future__ import annotations

from dataclasses import dataclass

from continual_slam.adaptation.options import AdaptiveCyclesOptions


@dataclass(frozen=True)
class CycleStopRule:
    """When a learner's update cycles on one frame stop early (see the module docstring)."""

    min_relative_decrease: float
    min_cycles: int
    learners: frozenset[str] | None = None

    @classmethod
    def from_options(cls, options: AdaptiveCyclesOptions) -> CycleStopRule | None:
        """The rule of `adaptation.adaptive_cycles`, None when it is off."""
        if not options.enabled:
            return None
        names = None if options.learners is None else frozenset(options.learners)
        return cls(options.min_relative_decrease, options.min_cycles, names)

    def applies_to(self, learner_name: str) -> bool:
        return self.learners is None or learner_name in self.learners

    def should_stop(self, loss_before_step: float, loss_after_step: float, steps: int) -> bool:
        """True when the learner stops after `steps` steps, the last of which took its loss from
        loss_before_step to loss_after_step."""
        if steps < self.min_cycles:
            return False
        scale = max(abs(loss_before_step), 1e-12)
        return (loss_before_step - loss_after_step) / scale < self.min_relative_decrease
