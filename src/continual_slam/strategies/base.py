"""ContinualStrategy: what each online step updates, and what survives from scene to scene.

The per-frame step (`continual_slam.adaptation.scene.SceneAdaptation`) owns the loop; a strategy
answers narrow questions through hooks and never reaches into the loop. The hooks run in this
fixed order:

    on_scene_start(scene)                          once, before the scene's first frame
    for every used frame t, with its online triplet x_t (t-2, t-1, t):
        for learner in updating_learners():        in the order listed
            batch = prepare_batch(learner, x_t, x_t)   e.g. replay mixing; x_t stays at index 0
            repeat update_cycles times:
                prediction = forward pass of learner on batch
                loss = prediction.terms.total + extra_loss(learner, batch, prediction)
                backward
                (a non-finite loss or gradient skips the rest of this cycle)
                gradients = after_backward(learner, gradients)   before the step
                learner.optimizer.step()
        after_frame(x_t)                           e.g. add x_t to the replay buffer
    on_scene_end(scene)                            once, after the last frame

Add-ons (`continual_slam.strategies.addons`: EWC, SI, MAS, distillation, ...) attach to a
learner (`addons={"generalizer": {"ewc": EwcAddon()}}`) and run after each of these hooks (before
it at scene end), chained by return values. The online loop calls the `run_<hook>` methods,
which call the strategy's hook and then its add-ons'; a strategy overrides only the hooks.
`prepare_batch(learner, batch, online)` and `after_backward(learner, gradients)` have one
contract in both: each is given what the one before it returned (the strategy, first, the
online triplet and the backward pass's gradients) and returns what the next one gets.

Before the first scene of a fresh run, `seed_from_pretraining(environment, triplets)` marks the
pre-training environment as seen and fills the buffer with its triplets (paper: the Cityscapes
data seeds the replay buffer).

The odometry of frame t is the pose (t-1 -> t) of `odometry_learner()` on x_t: from its last
update cycle when it adapts (weights after c - 1 updates on that frame, as the authors do), else
from a forward pass without gradients. `state_dict` / `load_state_dict` carry everything that
must survive between scenes and processes (weights, optimisers, buffer, bookkeeping).

In-scene checkpoints add `scene_state_dict()`: whatever the strategy built for the current scene
beyond `state_dict` (e.g. EWC's running Fisher sums, LwF's teacher). A run resumed inside a scene
loads `state_dict`, then `load_scene_state_dict(...)` instead of calling on_scene_start again. A
strategy that keeps per-scene attributes must extend both, or a resumed run would differ.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

from continual_slam.buffers import ReplayBuffer, ReplaySample
from continual_slam.data.resize import resize_triplet
from continual_slam.data.types import Triplet, collate_triplets
from continual_slam.learning import Learner, OptimizerFactory, TripletPrediction
from continual_slam.networks import DepthNet, PoseNet

if TYPE_CHECKING:
    from continual_slam.strategies.addons.base import StrategyAddon

STATE_FORMAT = "continual_slam.strategy"


@dataclass(frozen=True)
class SceneInfo:
    """The scene being deployed: its name, its environment label, its position in the stream."""

    name: str
    environment: str
    index: int


class ContinualStrategy(ABC):
    """Base class of every strategy; see the module docstring for the hook order.

    Constructed by Hydra from `conf/strategy/<name>.yaml` (with `_partial_: true`); the run then
    supplies the initial networks, the optimiser factory and the replay buffer. The learners live
    in `self.learners` (an nn.ModuleDict the online module registers, so they follow its device).
    `addons`: per adapting learner's name, its add-ons by name, in the order they run.
    """

    #: whether the strategy draws from / adds to a replay buffer (checked before a run starts)
    uses_replay: bool = False

    def __init__(
        self,
        depth_net: DepthNet,
        pose_net: PoseNet,
        optimizer: OptimizerFactory,
        buffer: ReplayBuffer | None = None,
        freeze_encoders: bool = True,
        addons: Mapping[str, Mapping[str, StrategyAddon]] | None = None,
    ) -> None:
        if self.uses_replay and buffer is None:
            raise ValueError(f"strategy {type(self).__name__} needs a replay buffer")
        self.optimizer_factory = optimizer
        self.freeze_encoders = freeze_encoders
        self.buffer = buffer if self.uses_replay else None
        self.seen_environments: list[str] = []
        self.scene: SceneInfo | None = None
        self.learners = nn.ModuleDict(self.build_learners(depth_net, pose_net))
        self.addons = self._check_addons(addons or {})

    # --- what a strategy must say -------------------------------------------------------------
    @abstractmethod
    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        """The learners, built from the initial networks (use `make_learner`)."""

    @abstractmethod
    def odometry_learner(self) -> Learner:
        """The learner whose pose is the odometry."""

    # --- hooks with defaults ------------------------------------------------------------------
    def on_scene_start(self, scene: SceneInfo) -> None:
        self.scene = scene

    def updating_learners(self) -> list[Learner]:
        return [learner for learner in self.learners.values() if learner.adapts]

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        """The batch `learner` adapts on; `batch` is the online triplet (B = 1) here, where the
        chain starts, and `online` stays at index 0 of what is returned."""
        return batch

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        return prediction.terms.total.new_zeros(())

    def after_backward(self, learner: Learner, gradients: dict[str, Tensor]) -> dict[str, Tensor]:
        """After each backward pass, before the optimiser step (e.g. Fisher estimates):
        `gradients`, the adapting parameters' by name; returns those the step uses (the same
        tensors unless it changes them)."""
        return gradients

    def after_frame(self, online: Triplet) -> None:
        """Called once per used frame after all updates."""

    def on_scene_end(self, scene: SceneInfo) -> None:
        if scene.environment not in self.seen_environments:
            self.seen_environments.append(scene.environment)
        self.scene = None

    def scene_state_dict(self) -> dict:
        """What on_scene_start built for the current scene (in-scene checkpoints)."""
        if self.scene is None:
            raise RuntimeError("scene_state_dict() is only defined inside a scene")
        return {"scene": asdict(self.scene), "addons": self._addon_states("scene_state_dict")}

    def load_scene_state_dict(self, state: dict) -> None:
        """Resume inside a scene (after load_state_dict), in place of on_scene_start."""
        self.scene = SceneInfo(**state["scene"])
        self._check_addon_states(state.get("addons", {}))
        for learner_name, addons in self.addons.items():
            for name, addon in addons.items():
                learner = self.learners[learner_name]
                addon.scene = self.scene
                addon.load_scene_state_dict(learner, state["addons"][learner_name][name])
                addon.follow_device(_device_of(learner))

    # --- what the online loop calls: the hook, then the learner's add-ons ------------------------
    def run_scene_start(self, scene: SceneInfo) -> None:
        self.on_scene_start(scene)
        for learner, addon in self._attached():
            addon.scene = scene
            addon.on_scene_start(learner, scene)
            addon.follow_device(_device_of(learner))

    def run_prepare_batch(self, learner: Learner, online: Triplet) -> Triplet:
        batch = self.prepare_batch(learner, online, online)
        for addon in self.addons.get(learner.name, {}).values():
            batch = addon.prepare_batch(learner, batch, online)
        return batch

    def run_extra_loss(
        self, learner: Learner, batch: Triplet, prediction: TripletPrediction
    ) -> Tensor:
        loss = self.extra_loss(learner, batch, prediction)
        for addon in self.addons.get(learner.name, {}).values():
            loss = loss + addon.extra_loss(learner, batch, prediction)
        return loss

    def run_after_backward(self, learner: Learner) -> None:
        addons = self.addons.get(learner.name, {})
        if not addons and type(self).after_backward is ContinualStrategy.after_backward:
            return  # nothing reads the gradients: no per-update dict of them
        parameters = {
            n: p for n, p in learner.named_parameters() if p.requires_grad and p.grad is not None
        }
        gradients = self.after_backward(learner, {n: p.grad for n, p in parameters.items()})
        for addon in addons.values():
            gradients = addon.after_backward(learner, gradients)
        for name, gradient in gradients.items():
            if gradient is not parameters[name].grad:
                parameters[name].grad = gradient

    def run_after_frame(self, online: Triplet) -> None:
        self.after_frame(online)
        for learner, addon in self._attached():
            addon.after_frame(learner, online)

    def run_scene_end(self, scene: SceneInfo) -> None:
        for learner, addon in self._attached():
            addon.on_scene_end(learner, scene)
            addon.scene = None
        self.on_scene_end(scene)

    def addon_counters(self) -> dict[str, int]:
        """Every add-on's counters over the run, as `<learner>_<addon>_<counter>`."""
        return {
            f"{learner_name}_{name}_{key}": int(value)
            for learner_name, addons in self.addons.items()
            for name, addon in addons.items()
            for key, value in addon.counters().items()
        }

    def _attached(self) -> list[tuple[Learner, StrategyAddon]]:
        return [
            (self.learners[name], addon)
            for name, addons in self.addons.items()
            for addon in addons.values()
        ]

    def _check_addons(
        self, addons: Mapping[str, Mapping[str, StrategyAddon]]
    ) -> dict[str, dict[str, StrategyAddon]]:
        """The add-ons as plain dicts; each on an adapting learner of this strategy."""
        adapting = [name for name, learner in self.learners.items() if learner.adapts]
        checked = {}
        for learner_name, by_name in addons.items():
            if learner_name not in adapting:
                raise ValueError(
                    f"add-ons for learner {learner_name!r}: {type(self).__name__} has the "
                    f"adapting learners {adapting}"
                )
            if by_name:
                checked[str(learner_name)] = {str(k): v for k, v in by_name.items()}
        from continual_slam.strategies.addons.base import check_addon_order  # imports this

        for learner_name, by_name in checked.items():
            check_addon_order(learner_name, by_name)
            for addon in by_name.values():
                addon.on_attach(self, self.learners[learner_name])
        return checked

    # --- helpers for subclasses ---------------------------------------------------------------
    def make_learner(
        self, name: str, depth_net: DepthNet, pose_net: PoseNet, adapts: bool = True
    ) -> Learner:
        return Learner(
            name,
            depth_net,
            pose_net,
            self.optimizer_factory if adapts else None,
            freeze_encoders=self.freeze_encoders,
        )

    def replay_batch(self, online: Triplet) -> Triplet:
        """The online triplet followed by one buffer sample of every other environment.

        Replay samples are resized to the online image size (intrinsics rescaled with them).
        """
        assert self.buffer is not None and self.scene is not None
        others = [env for env in self.buffer.environments() if env != self.scene.environment]
        height, width = online.target.shape[-2:]
        replayed = [
            resize_triplet(self.buffer.sample(1, environment=env)[0].to_triplet(), height, width)
            for env in others
        ]
        device = online.target.device
        return collate_triplets([online] + [r.to(device) for r in replayed])

    def add_to_buffer(self, online: Triplet, environment: str | None = None) -> None:
        """Store a B = 1 triplet under `environment` (default: the current scene's), with a
        descriptor when the buffer's policy needs one."""
        assert self.buffer is not None
        if environment is None:
            assert self.scene is not None, "outside a scene the environment must be given"
            environment = self.scene.environment
        features = None
        if self.buffer.needs_features:
            with torch.no_grad():
                deepest = self.odometry_learner().depth_net.encode(online.target)[-1]
            features = deepest.mean(dim=(2, 3))[0]  # mean-pooled layer-4 features, as CoVIO
        self.buffer.add(ReplaySample.from_triplet(online, environment, features))

    def seed_from_pretraining(self, environment: str, triplets: Iterable[Triplet]) -> int:
        """Mark the pre-training environment as seen and, when the strategy replays, add its
        triplets (B = 1 each) to the buffer, so the first deployment already rehearses it.
        Returns the number of triplets added."""
        if environment not in self.seen_environments:
            self.seen_environments.append(environment)
        if self.buffer is None:
            return 0
        added = 0
        for triplet in triplets:
            self.add_to_buffer(triplet, environment)
            added += 1
        return added

    # --- state --------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything that must survive between scenes and processes."""
        return {
            "format": STATE_FORMAT,
            "strategy": type(self).__name__,
            "learners": {name: learner.learner_state() for name, learner in self.learners.items()},
            "seen_environments": list(self.seen_environments),
            "buffer": None if self.buffer is None else self.buffer.state_dict(),
            "extra": self.extra_state(),
            "addons": self._addon_states("state_dict"),
        }

    def load_state_dict(self, state: dict) -> None:
        if state.get("format") != STATE_FORMAT:
            raise ValueError("not a continual_slam strategy state")
        if state.get("strategy") != type(self).__name__:
            raise ValueError(
                f"strategy state was saved by {state.get('strategy')!r}, "
                f"not {type(self).__name__!r}"
            )
        if set(state["learners"]) != set(self.learners):
            raise ValueError(
                f"strategy state holds learners {sorted(state['learners'])}, "
                f"expected {sorted(self.learners)}"
            )
        for name, learner in self.learners.items():
            learner.load_learner_state(state["learners"][name])
        self.seen_environments = list(state["seen_environments"])
        if self.buffer is not None:
            if state["buffer"] is None:
                raise ValueError("strategy state has no replay buffer to restore")
            self.buffer.load_state_dict(state["buffer"])
        self.load_extra_state(state["extra"])
        self._check_addon_states(state.get("addons", {}))
        for learner_name, addons in self.addons.items():
            for name, addon in addons.items():
                addon.load_state_dict(state["addons"][learner_name][name])

    def _addon_states(self, method: str) -> dict[str, dict[str, dict]]:
        """Each add-on's `method()` (state_dict or scene_state_dict), by learner and name."""
        return {
            learner_name: {name: getattr(addon, method)() for name, addon in addons.items()}
            for learner_name, addons in self.addons.items()
        }

    def _check_addon_states(self, states: dict) -> None:
        saved = {learner: sorted(by_name) for learner, by_name in states.items()}
        expected = {learner: sorted(by_name) for learner, by_name in self.addons.items()}
        if saved != expected:
            raise ValueError(f"strategy state holds the add-ons {saved}, expected {expected}")

    def extra_state(self) -> dict:
        """Strategy-specific state beyond learners and buffer (override together with load)."""
        return {}

    def load_extra_state(self, state: dict) -> None:
        """Restore what `extra_state` returned."""


def _device_of(learner: Learner) -> torch.device:
    """Where the learner's parameters are (the CPU for one without parameters)."""
    parameter = next(learner.parameters(), None)
    return torch.device("cpu") if parameter is None else parameter.device
