"""`python train.py`'s deployment from its composed config: the config's objects built, the
pre-training stage run when the stream has one, then `continual_slam.deploy.stream.run_stream`.

The run folder: `continual_slam.deploy.outputs` (per scene) and `state/` (theta_i after each
scene, resumable); `init_state=PATH` starts from another run's state folder instead of
`model.weights`.
"""

from __future__ import annotations

import inspect
import json
import logging
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import lightning as L
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from continual_slam.deploy.build import (
    build_loggers,
    build_networks,
    build_trainer,
    trainer_device,
)
from continual_slam.deploy.config_schema import adaptation_options, pretraining_options
from continual_slam.deploy.depth_evaluation import DepthEvaluation
from continual_slam.deploy.fingerprint import config_fingerprint
from continual_slam.deploy.pretraining import (
    build_pretraining_triplets,
    evenly_spaced,
    pretrain_weights,
    pretraining_scene_configs,
    wants_pretraining,
)
from continual_slam.deploy.stream import Deployment, run_stream
from continual_slam.deploy.validation import validate_adaptation_config
from continual_slam.errors import ConfigError, UserError
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.run_fingerprint import check_fingerprint, has_resumable_state
from continual_slam.run_lock import run_folder_lock
from continual_slam.strategies import ContinualStrategy
from continual_slam.strategies.addons import StrategyAddon

log = logging.getLogger(__name__)


def build_strategy(cfg: DictConfig, model_cfg: DictConfig | None = None) -> ContinualStrategy:
    """The strategy with its initial networks (from `model_cfg`, default `cfg.model`), optimiser
    factory and (if it replays) buffer."""
    options = adaptation_options(cfg)
    depth_net, pose_net = build_networks(cfg.model if model_cfg is None else model_cfg)
    strategy_cfg = cfg.strategy.copy()
    with open_dict(strategy_cfg):
        addons_cfg = strategy_cfg.pop("addons", None) or {}
    strategy_factory = instantiate(strategy_cfg)
    buffer = instantiate(cfg.buffer) if strategy_factory.func.uses_replay else None
    return strategy_factory(
        depth_net=depth_net,
        pose_net=pose_net,
        optimizer=instantiate(options.optimizer),
        buffer=buffer,
        freeze_encoders=options.freeze_encoders,
        addons=build_addons(addons_cfg, cfg),
        **loss_argument(strategy_factory.func, cfg),
    )


def loss_argument(component: type, cfg: DictConfig) -> dict[str, SelfSupervisedLoss]:
    """`{"loss": the online updates' loss}` when `component`'s constructor takes a `loss`
    (a strategy or an add-on that computes the objective itself), else `{}`: the one way the
    loss reaches a component, with the online overrides (`build_adaptation_loss`)."""
    if "loss" not in inspect.signature(component).parameters:
        return {}
    return {"loss": build_adaptation_loss(cfg)}


def build_addons(addons_cfg: DictConfig, cfg: DictConfig) -> dict[str, dict[str, StrategyAddon]]:
    """`strategy.addons` ({learner: {name: config}}) built; an add-on whose constructor takes a
    `loss` gets the online updates' loss (`loss_argument`)."""
    addons: dict[str, dict[str, StrategyAddon]] = {}
    for learner, by_name in addons_cfg.items():
        for name, node in by_name.items():
            extra = loss_argument(get_class(node._target_), cfg)
            addons.setdefault(str(learner), {})[str(name)] = instantiate(node, **extra)
    return addons


def run_adaptation(cfg: DictConfig, output_dir: Path, command: str | None = None) -> Path:
    """Deploy over `cfg.stream.scenes`; returns the path of summary.json (see `run_stream`;
    its wall time includes the pre-training, a resumed run counts only its last call). Holds
    the run folder's lock throughout (continual_slam.run_lock). A folder with saved state is
    resumed only with the settings it was made with (`continual_slam.deploy.fingerprint`),
    checked before any work; `resume=force` continues it with other settings."""
    with run_folder_lock(output_dir):
        return _run_adaptation(cfg, Path(output_dir), command)


def _run_adaptation(cfg: DictConfig, output_dir: Path, command: str | None) -> Path:
    started_at = time.perf_counter()
    force_resume = resume_forced(cfg)
    fingerprint = config_fingerprint(cfg)
    check_fingerprint(output_dir / "state", fingerprint, force_resume)
    deployment = deployment_from_config(cfg, output_dir)
    init_state = cfg.get("init_state")
    try:
        summary_path = run_stream(
            deployment,
            ConfiguredScenes(cfg.stream.scenes),
            output_dir,
            command=command,
            init_state=Path(str(init_state)) if init_state else None,
            started_at=started_at,
            heldout_scenes=ConfiguredScenes(cfg.stream.get("heldout_scenes") or []),
            fingerprint=fingerprint,
            force_resume=force_resume,
        )
    finally:
        if deployment.viewer is not None:
            deployment.viewer.close()
    check_pipeline(summary_path, cfg.get("checks") or {})
    if not OmegaConf.select(cfg, "outputs.keep_state", default=True):
        shutil.rmtree(output_dir / "state", ignore_errors=True)
        log.info("removed %s (outputs.keep_state=false)", output_dir / "state")
    return summary_path


RESUME_CHOICES = ("auto", "force")

#: said once when a run adapts from random weights (a stream without pre-training, no weights)
RANDOM_START_WARNING = (
    "the networks start from random weights: this stream has no pre-training stage and "
    "model.weights.path is not set, so the first scene teaches depth and motion from nothing. "
    "Give model.weights.path=<weights.pt> (e.g. the pre-training of a synthetic run: "
    "<run>/pretrain/weights.pt, or python train.py --config-name pretrain) or init_state=<a "
    "run's state/> to start from trained networks"
)


def resume_forced(cfg: DictConfig) -> bool:
    """`cfg.resume`: "auto" (default) continues saved state made with the same settings,
    "force" also with other ones."""
    choice = str(cfg.get("resume") or "auto")
    if choice not in RESUME_CHOICES:
        raise ConfigError(f"resume must be one of {list(RESUME_CHOICES)}, got {choice!r}")
    return choice == "force"


class PipelineCheckFailed(UserError, RuntimeError):
    """A run's `checks` were not met (its summary names the run)."""


def check_pipeline(summary_path: Path, minimums: Mapping[str, float]) -> None:
    """Raise PipelineCheckFailed unless, for each metrics.json key of `minimums` (the config's
    `checks`), some scene of the run reached that value: what a pipeline check such as
    experiment=smoke_slam can assert about a run whose numbers mean nothing."""
    rows = json.loads(Path(summary_path).read_text())["scenes"]
    unmet = []
    for key, minimum in minimums.items():
        best = max((row.get(key) or 0 for row in rows), default=0)
        if best < minimum:
            unmet.append(f"{key} >= {minimum} (the most: {best})")
    if unmet:
        raise PipelineCheckFailed(
            f"{summary_path}: the run's pipeline check failed, no scene has {'; '.join(unmet)}"
        )


def deployment_from_config(cfg: DictConfig, output_dir: Path) -> Deployment:
    """The config's Deployment for a run in `output_dir`: checked, seeded, loggers built (the
    config logged to them), and the strategy pre-trained first when the run starts fresh."""
    validate_adaptation_config(cfg)
    options = adaptation_options(cfg)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    loggers = build_loggers(cfg.get("logger"))
    for logger in loggers:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    if not has_resumable_state(output_dir / "state") and not cfg.get("init_state"):
        strategy, start_step = _pretrained_strategy(cfg, output_dir, loggers)
    else:  # the saved state replaces the weights: no pre-training
        strategy, start_step = build_strategy(cfg), 0

    def make_trainer(label: str) -> L.Trainer:
        return build_trainer(
            cfg.trainer,
            output_dir,
            progress_label=label,
            logger=loggers or False,
            max_epochs=1,
            max_steps=-1,
            enable_checkpointing=False,
        )

    return Deployment(
        strategy,
        build_adaptation_loss(cfg),
        instantiate(cfg.slam),
        options,
        seed=int(cfg.seed),
        loggers=loggers,
        trainer=make_trainer,
        device=trainer_device(cfg.trainer),
        start_step=start_step,
        overlay_video=bool(cfg.outputs.video),
        frame_images=bool(OmegaConf.select(cfg, "outputs.frames", default=False)),
        viewer=live_viewer(cfg),
        figures=bool(cfg.outputs.figures),
        depth=DepthEvaluation(**OmegaConf.to_container(cfg.evaluation.depth, resolve=True)),
    )


def live_viewer(cfg: DictConfig):
    """The live viewer of `cfg.viewer` (`enabled`, `host`, `port`), None when not enabled; viser
    is imported only then."""
    if not OmegaConf.select(cfg, "viewer.enabled", default=False):
        return None
    from continual_slam.viewer.live import LiveViewer

    return LiveViewer(host=str(cfg.viewer.host), port=int(cfg.viewer.port))


class ConfiguredScenes(Sequence):
    """The stream's scenes from their configs, each built when it is reached."""

    def __init__(self, scene_cfgs: ListConfig) -> None:
        self.scene_cfgs = scene_cfgs

    def __len__(self) -> int:
        return len(self.scene_cfgs)

    def __getitem__(self, index: int):
        return instantiate(self.scene_cfgs[index])


def _pretrained_strategy(
    cfg: DictConfig, output_dir: Path, loggers: list
) -> tuple[ContinualStrategy, int]:
    """The strategy before the first scene and the loggers' step after its pre-training: pre-
    trained when the run has no weights, its buffer seeded with the pre-training scenes."""
    if not pretraining_scene_configs(cfg):
        if not OmegaConf.select(cfg, "model.weights.path"):
            log.warning(RANDOM_START_WARNING)
        return build_strategy(cfg), 0
    options = pretraining_options(cfg)
    model_cfg, start_step = cfg.model, 0
    triplets, environment = build_pretraining_triplets(cfg)
    if wants_pretraining(cfg):
        weights = pretrain_weights(cfg, triplets, output_dir, loggers)
        model_cfg = OmegaConf.merge(
            cfg.model, {"weights": {"path": str(weights), "format": "native"}}
        )
        start_step = options.steps
        L.seed_everything(
            cfg.seed, workers=True, verbose=False
        )  # the same state whether or not cached
    strategy = build_strategy(cfg, model_cfg)
    if options.seed_buffer:
        samples = evenly_spaced(triplets, options.buffer_samples)
        added = strategy.seed_from_pretraining(environment, samples)
        log.info("replay buffer seeded with %d %s triplets", added, environment)
    return strategy, start_step


def build_adaptation_loss(cfg: DictConfig) -> SelfSupervisedLoss:
    """`cfg.loss` as the online updates use it: restricted to `adaptation.loss_scales` when set
    (an approximation), and with `adaptation.automask` in place of `loss.automask` when set."""
    options = adaptation_options(cfg)
    overrides = {}
    if options.loss_scales is not None:
        overrides["scales"] = list(options.loss_scales)
    if options.automask is not None:
        overrides["automask"] = options.automask
    return instantiate(cfg.loss, **overrides)
