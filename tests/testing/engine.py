"""Building strategies and running them over tiny scenes in tests."""

from __future__ import annotations

import copy
import functools

import torch

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.adaptation.frames import SceneFrames
from continual_slam.adaptation.options import AdaptationOptions, AsynchronousOptions
from continual_slam.adaptation.scene import SceneAdaptation
from continual_slam.buffers import UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import ADDONS, STRATEGIES
from continual_slam.slam import OdometryBackend
from continual_slam.strategies import ContinualStrategy, SceneInfo

HEIGHT, WIDTH = 32, 64


def tiny_scene(seed: int = 0, environment: str = "toy", num_frames: int = 6) -> ToyScene:
    return ToyScene(
        num_frames=num_frames, height=HEIGHT, width=WIDTH, seed=seed, environment=environment
    )


# conf/strategy presets that combine a strategy with add-ons, spelled as make_strategy takes them
PRESETS = {
    "ewc": "expert+network.ewc",
    "dual_ewc": "dual+generalizer.ewc",
    "general_si": "general+network.si",
    "general_mas": "general+network.mas",
    "general_agem": "general+network.agem",
    "general_agem_unprojected": "general+network.agem",
    "general_der": "general+network.der",
    "expert_distill": "expert+network.distill",
}
# offline's after-scene phase in two steps instead of 200 (the tests need it to run, not
# converge), on the loss the run would give it
STRATEGY_ARGUMENTS = {"offline": {"offline_steps": 2, "loss": SelfSupervisedLoss()}}
# what the run gives an add-on: its YAML's `buffer: ${buffer}`, the config adapter's `loss`
ADDON_ARGUMENTS = {
    "der": lambda: {"buffer": UnboundedBuffer(seed=1)},
    "mir": lambda: {"loss": SelfSupervisedLoss()},
}


@functools.cache
def _seeded_networks(seed: int) -> tuple[DepthNet, PoseNet, torch.Tensor]:
    torch.manual_seed(seed)
    depth_net, pose_net = DepthNet(), PoseNet()
    return depth_net, pose_net, torch.get_rng_state()


def seeded_networks(seed: int) -> tuple[DepthNet, PoseNet]:
    """What `torch.manual_seed(seed); DepthNet(), PoseNet()` gives, global generator included,
    as copies of networks built once per seed and process (building one takes ~0.3 s)."""
    depth_net, pose_net, generator_state = _seeded_networks(seed)
    torch.set_rng_state(generator_state)
    return copy.deepcopy(depth_net), copy.deepcopy(pose_net)


def make_strategy(name: str, seed: int = 0, buffer=None, **addon_options) -> ContinualStrategy:
    """A registered strategy, a preset, or "strategy+learner.addon+...": e.g.
    "dual+generalizer.ewc" (the add-ons with their defaults, or `addon_options[addon]`)."""
    strategy_name, *attached = PRESETS.get(name, name).split("+")
    addons: dict[str, dict] = {}
    for spec in attached:
        learner, addon = spec.split(".")
        arguments = ADDON_ARGUMENTS.get(addon, dict)() | addon_options.get(addon, {})
        addons.setdefault(learner, {})[addon] = ADDONS.get(addon)(**arguments)
    cls = STRATEGIES.get(strategy_name)
    if buffer is None and cls.uses_replay:
        buffer = UnboundedBuffer(seed=seed)
    depth_net, pose_net = seeded_networks(seed)
    return cls(
        depth_net=depth_net,
        pose_net=pose_net,
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4),
        buffer=buffer,
        addons=addons,
        **STRATEGY_ARGUMENTS.get(strategy_name, {}),
    )


def run_scene(
    strategy: ContinualStrategy,
    scene,
    index: int = 0,
    update_cycles: int = 2,
    min_distance_m: float = 0.2,
    seed: int = 0,
    fast_path=True,
    max_consecutive_faults: int = 10,
    checkpoint_every: int = 0,
    on_checkpoint=None,
    resume: dict | None = None,
    slam=None,
    asynchronous=None,
    options: AdaptationOptions | None = None,
    depth_scorer=None,
    device: str = "cpu",
    loggers=(),
    observers=(),
) -> SceneAdaptation:
    """Deploy the strategy on one scene with the plain per-frame step (no Trainer: the batch
    job's LightningModule drives the same step, tests/deploy); returns the finished adaptation.

    fast_path: True, False (the naive step) or FastPathOptions; asynchronous: enabled
    AsynchronousOptions or None; `options` replaces the AdaptationOptions built from the
    arguments before it. With `resume` (an adaptation's scene_checkpoint()) the scene continues
    at its next frame. device: where the learners run; loggers get the per-frame scalars;
    observers are called after every frame's step (SceneAdaptation's)."""
    if isinstance(fast_path, FastPathOptions):
        reuses = fast_path
    else:
        reuses = FastPathOptions() if fast_path else FastPathOptions.naive()
    adaptation = SceneAdaptation(
        strategy,
        SelfSupervisedLoss(),
        OdometryBackend() if slam is None else slam,
        SceneInfo(name=scene.scene_name, environment=scene.environment, index=index),
        options
        or AdaptationOptions(
            update_cycles=update_cycles,
            min_distance_m=min_distance_m,
            max_consecutive_faults=max_consecutive_faults,
            checkpoint_every_frames=checkpoint_every,
            asynchronous=asynchronous or AsynchronousOptions(),
        ),
        seed=seed,
        fast_path=reuses,
        on_checkpoint=on_checkpoint,
        resume=resume,
        depth_scorer=depth_scorer,
        loggers=loggers,
        observers=observers,
    )
    strategy.learners.to(device)
    adaptation.start()
    first_index = 0 if resume is None else int(resume["next_frame"])
    for frame in SceneFrames(scene, first_index):
        adaptation.step(frame)
    adaptation.end()
    return adaptation


def parameters_of(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}
