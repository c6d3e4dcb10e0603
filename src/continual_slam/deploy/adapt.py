"""The continual deployment job: `python train.py` runs a strategy over a stream of scenes.

Per scene it writes `scenes/NN_<environment>_<scene>/` (trajectory.txt in KITTI format,
frame_indices.txt, metrics.json, trajectory.png, the per-frame frames.csv and diagnostics.png)
and then the state theta_i to `state/`; at the end `summary.json` and a table. A run folder
that already holds state resumes with the next unfinished scene (inside it, from
`state/scene_checkpoint.pt`, with adaptation.checkpoint_every_frames > 0); `init_state=PATH`
starts from another run's state folder instead.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from pathlib import Path

import lightning as L
import numpy as np
from hydra.utils import instantiate
from lightning.pytorch.loggers import Logger, WandbLogger
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

from continual_slam.allocator import fix_mmap_threshold, release_free_heap
from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.deploy.build import build_loggers, build_networks, build_trainer
from continual_slam.deploy.pretraining import (
    build_pretraining_triplets,
    evenly_spaced,
    pretrain_weights,
    pretraining_scene_configs,
    wants_pretraining,
)
from continual_slam.deploy.validation import validate_adaptation_config
from continual_slam.evaluation.frame_diagnostics import (
    frames_table,
    plot_frame_diagnostics,
    with_ground_truth_steps,
    write_frames_csv,
)
from continual_slam.evaluation.plots import plot_trajectory_top_down
from continual_slam.evaluation.run_summary import format_summary_table, plot_run_summary
from continual_slam.evaluation.trajectory_io import format_kitti_poses
from continual_slam.evaluation.trajectory_metrics import scene_trajectory_metrics
from continual_slam.lit.asynchronous import AsyncOptions
from continual_slam.lit.fast_path import FastPathOptions
from continual_slam.lit.online import OnlineAdaptationModule, SceneFrames
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.provenance import git_revision
from continual_slam.run_state import (
    SCENE_CHECKPOINT_FILE,
    SceneCheckpoint,
    StreamProgress,
    load_run_state,
    load_scene_checkpoint,
    remove_scene_checkpoint,
    save_run_state,
    save_scene_checkpoint,
)
from continual_slam.strategies import ContinualStrategy, SceneInfo

log = logging.getLogger(__name__)


def build_strategy(cfg: DictConfig, model_cfg: DictConfig | None = None) -> ContinualStrategy:
    """The strategy with its initial networks (from `model_cfg`, default `cfg.model`), optimiser
    factory and (if it replays) buffer."""
    depth_net, pose_net = build_networks(cfg.model if model_cfg is None else model_cfg)
    strategy_factory = instantiate(cfg.strategy)
    buffer = instantiate(cfg.buffer) if strategy_factory.func.uses_replay else None
    return strategy_factory(
        depth_net=depth_net,
        pose_net=pose_net,
        optimizer=instantiate(cfg.adaptation.optimizer),
        buffer=buffer,
        freeze_encoders=cfg.adaptation.freeze_encoders,
    )


def run_adaptation(cfg: DictConfig, output_dir: Path, command: str | None = None) -> Path:
    """Deploy over `cfg.stream.scenes`; returns the path of summary.json.

    summary.json holds one row per scene (metrics.json's values) and where they came from: the
    git revision, `command` (the command line that started the run) and the wall time of this
    call, pre-training included (a resumed run counts only its last call)."""
    call_started = time.perf_counter()
    validate_adaptation_config(cfg)
    configure_heap(cfg.adaptation)
    # Eval mode is deliberate: batch norm keeps its running statistics during adaptation.
    warnings.filterwarnings("ignore", message=r"Found \d+ module\(s\) in eval mode")
    L.seed_everything(cfg.seed, workers=True)
    loggers = build_loggers(cfg.get("logger"))
    for logger in loggers:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    state_dir = output_dir / "state"
    saved = load_run_state(state_dir)
    if saved is None and not cfg.get("init_state"):
        strategy, progress = _start_fresh(cfg, output_dir, state_dir, loggers)
    else:
        strategy = build_strategy(cfg)
        progress = _restore(cfg, strategy, state_dir, saved)
    checkpoint = _valid_scene_checkpoint(state_dir, progress)
    if checkpoint is not None:
        strategy.load_state_dict(checkpoint.strategy_state)
        log.info(
            "resuming scene %s at frame %d",
            checkpoint.scene_folder,
            checkpoint.module_state["next_frame"],
        )
    checkpoint_every = int(cfg.adaptation.get("checkpoint_every_frames") or 0)
    loss = build_adaptation_loss(cfg)
    slam = instantiate(cfg.slam)

    summary = _read_summary(output_dir)
    for index, scene_cfg in enumerate(cfg.stream.scenes):
        scene = instantiate(scene_cfg)
        info = SceneInfo(
            name=str(scene.scene_name), environment=str(scene.environment), index=index
        )
        folder_name = f"{index:02d}_{info.environment}_{info.name}"
        if index < len(progress.completed_scenes):
            if progress.completed_scenes[index] != folder_name:
                raise ValueError(
                    f"{state_dir}: the saved state finished scene "
                    f"{progress.completed_scenes[index]!r} at position {index}, but the stream "
                    f"now has {folder_name!r} there; use a new run folder"
                )
            continue
        log.info("scene %d/%d: %s", index + 1, len(cfg.stream.scenes), folder_name)
        resume = None
        if checkpoint is not None:
            if checkpoint.scene_folder != folder_name:
                raise ValueError(
                    f"{state_dir / SCENE_CHECKPOINT_FILE} is inside scene "
                    f"{checkpoint.scene_folder!r}, but the stream now has {folder_name!r} there; "
                    "use a new run folder"
                )
            resume, checkpoint = checkpoint.module_state, None

        def save_checkpoint(module: OnlineAdaptationModule, folder_name=folder_name) -> None:
            save_scene_checkpoint(
                state_dir,
                SceneCheckpoint(
                    strategy.state_dict(), progress, folder_name, module.scene_checkpoint()
                ),
            )

        module = OnlineAdaptationModule(
            strategy,
            loss,
            slam,
            info,
            update_cycles=cfg.adaptation.update_cycles,
            min_distance_m=cfg.adaptation.min_distance_m,
            seed=cfg.seed + index,
            stream_step_offset=progress.logger_step,
            fast_path=fast_path_options(cfg.adaptation),
            max_consecutive_faults=int(cfg.adaptation.get("max_consecutive_faults", 10)),
            checkpoint_every=checkpoint_every,
            on_checkpoint=save_checkpoint if checkpoint_every else None,
            resume=resume,
            max_speed_mps=float(cfg.adaptation.get("max_speed_mps", 70.0)),
            asynchronous=async_options(cfg.adaptation),
        )
        trainer = build_trainer(
            cfg.trainer,
            output_dir,
            progress_label=f"scene {index + 1}/{len(cfg.stream.scenes)} {folder_name}",
            logger=loggers or False,
            max_epochs=1,
            max_steps=-1,
            enable_checkpointing=False,
        )
        first_index = 0 if resume is None else int(resume["next_frame"])
        loader = DataLoader(
            SceneFrames(scene, first_index),
            batch_size=None,
            num_workers=cfg.adaptation.num_workers,
        )
        started = time.perf_counter()
        trainer.fit(module, train_dataloaders=loader)
        wall_s = time.perf_counter() - started
        folder = output_dir / "scenes" / folder_name
        metrics = write_scene_outputs(folder, module, scene, wall_s)
        step = progress.logger_step + module.frames_total
        for logger in loggers:
            logger.log_metrics(
                {f"scene/{k}": v for k, v in metrics.items() if isinstance(v, int | float)},
                step=step,
            )
        columns, rows = write_frame_diagnostics(folder, module, scene)
        log_frame_diagnostics(loggers, folder, columns, rows, step)
        progress.completed_scenes.append(folder_name)
        progress.logger_step += module.frames_total
        summary.append({"scene": folder_name, **metrics})
        save_run_state(state_dir, strategy.state_dict(), progress)
        remove_scene_checkpoint(state_dir)
        if strategy.buffer is not None:
            strategy.buffer.purge()
        _write_summary(output_dir, summary, command, time.perf_counter() - call_started)
        if cfg.adaptation.get("release_heap_after_scene", True):
            release_free_heap()
    if summary:
        plot_run_summary(output_dir / "summary.png", output_dir / "scenes", summary)
        for logger in loggers:
            if isinstance(logger, WandbLogger):
                logger.log_image(key="summary", images=[str(output_dir / "summary.png")])
    print(format_summary_table(summary))
    return output_dir / "summary.json"


def _start_fresh(
    cfg: DictConfig, output_dir: Path, state_dir: Path, loggers: list
) -> tuple[ContinualStrategy, StreamProgress]:
    """The strategy before the first scene: pre-trained when the run has no weights, its buffer
    seeded with the pre-training scenes; that state is saved so a resumed run skips this."""
    model_cfg, progress = cfg.model, StreamProgress()
    if not pretraining_scene_configs(cfg):
        return build_strategy(cfg), progress
    triplets, environment = build_pretraining_triplets(cfg)
    if wants_pretraining(cfg):
        weights = pretrain_weights(cfg, triplets, output_dir, loggers)
        model_cfg = OmegaConf.merge(
            cfg.model, {"weights": {"path": str(weights), "format": "native"}}
        )
        progress.logger_step = int(cfg.pretraining.steps)
        L.seed_everything(cfg.seed, workers=True)  # the same state whether or not cached
    strategy = build_strategy(cfg, model_cfg)
    if cfg.pretraining.seed_buffer:
        samples = evenly_spaced(triplets, cfg.pretraining.get("buffer_samples"))
        added = strategy.seed_from_pretraining(environment, samples)
        log.info("replay buffer seeded with %d %s triplets", added, environment)
    save_run_state(state_dir, strategy.state_dict(), progress)
    return strategy, progress


def _restore(
    cfg: DictConfig, strategy: ContinualStrategy, state_dir: Path, saved
) -> StreamProgress:
    if saved is not None:
        strategy_state, progress = saved
        strategy.load_state_dict(strategy_state)
        log.info("resuming %s after %d scenes", state_dir, len(progress.completed_scenes))
        return progress
    if cfg.get("init_state"):
        source = Path(str(cfg.init_state)).expanduser()
        saved = load_run_state(source)
        if saved is None:
            raise FileNotFoundError(f"init_state {source} holds no saved state")
        strategy.load_state_dict(saved[0])
        log.info("starting from the state in %s", source)
    return StreamProgress()


def _valid_scene_checkpoint(state_dir: Path, progress: StreamProgress) -> SceneCheckpoint | None:
    """The in-scene checkpoint that continues `progress`, or None; a stale one is removed."""
    checkpoint = load_scene_checkpoint(state_dir)
    if checkpoint is None:
        return None
    if checkpoint.progress.completed_scenes != progress.completed_scenes:
        # killed after the scene's state was saved and before its checkpoint was removed
        log.info("removing the stale in-scene checkpoint of %s", checkpoint.scene_folder)
        remove_scene_checkpoint(state_dir)
        return None
    return checkpoint


def configure_heap(adaptation: DictConfig) -> None:
    """Pin glibc's mmap threshold to `adaptation.mmap_threshold_bytes` (null: leave glibc's
    dynamic one), process-wide; see `continual_slam.allocator`."""
    threshold = adaptation.get("mmap_threshold_bytes")
    if threshold is not None:
        fix_mmap_threshold(int(threshold))


def build_adaptation_loss(cfg: DictConfig) -> SelfSupervisedLoss:
    """`cfg.loss` as the online updates use it: restricted to `adaptation.loss_scales` when set
    (an approximation), and with `adaptation.automask` in place of `loss.automask` when set."""
    overrides = {}
    scales = cfg.adaptation.get("loss_scales")
    if scales is not None:
        overrides["scales"] = list(scales)
    automask = cfg.adaptation.get("automask")
    if automask is not None:
        overrides["automask"] = bool(automask)
    return instantiate(cfg.loss, **overrides)


def fast_path_options(adaptation: DictConfig) -> FastPathOptions:
    """The online step's reuses: `adaptation.fast_path` (true: the exact ones, false: the naive
    step) with `split_replay` and `channels_last` (exact up to rounding only) on request."""
    if not adaptation.fast_path:
        return FastPathOptions.naive()
    return FastPathOptions(
        split_replay=bool(adaptation.split_replay), channels_last=bool(adaptation.channels_last)
    )


def async_options(adaptation: DictConfig) -> AsyncOptions | None:
    """The asynchronous mode's options from `adaptation.asynchronous` (None: synchronous)."""
    asynchronous = adaptation.get("asynchronous")
    if asynchronous is None or not asynchronous.enabled:
        return None
    return AsyncOptions(int(asynchronous.max_lag_frames), bool(asynchronous.realtime))


def write_scene_outputs(folder: Path, module: OnlineAdaptationModule, scene, wall_s: float) -> dict:
    """Trajectory, frame indices, metrics.json and trajectory.png of one finished scene."""
    folder.mkdir(parents=True, exist_ok=True)
    frame_indices, pred_T_world_cam = module.slam.trajectory()
    atomic_write_bytes(folder / "trajectory.txt", format_kitti_poses(pred_T_world_cam).encode())
    atomic_write_bytes(
        folder / "frame_indices.txt", "".join(f"{i}\n" for i in frame_indices).encode()
    )
    metrics: dict = {
        "environment": module.scene.environment,
        "frames_total": module.frames_total,
        "frames_used": module.frames_used,
        "frames_skipped": module.frames_skipped,
        "frames_unreadable": len(module.unreadable_frames),
        "speed_source": getattr(scene, "speed_source_description", None),
        "unreadable_frame_indices": module.unreadable_frames,
        "nonfinite_updates": module.nonfinite_updates,
        **module.input_guard.counts,
        "seconds_per_frame": module.seconds_adapting / max(module.frames_used, 1),
        "wall_seconds": wall_s,
        **module.async_summary(),
        **module.slam.summary(),
        **module.slam.write_outputs(folder),
    }
    gt_all = getattr(scene, "ground_truth_T_world_cam", None)
    gt = None
    if gt_all is not None and len(frame_indices) >= 2:
        gt = np.asarray(gt_all)[frame_indices]
        times = getattr(scene, "times_s", None)
        times = None if times is None else np.asarray(times)[frame_indices]
        metrics.update(scene_trajectory_metrics(gt, pred_T_world_cam, times))
        _, odometry_T_world_cam = module.slam.odometry_trajectory()
        metrics["ate_m_odometry"] = scene_trajectory_metrics(gt, odometry_T_world_cam, times)[
            "ate_m"
        ]
        gt = np.linalg.inv(gt[0]) @ gt
        atomic_write_bytes(folder / "ground_truth.txt", format_kitti_poses(gt).encode())
    else:
        metrics.update(
            {
                "t_err_percent": None,
                "r_err_deg_per_100m": None,
                "ate_m": None,
                "rpe_trans_m": None,
                "ate_m_odometry": None,
            }
        )
    atomic_write_bytes(folder / "metrics.json", (json.dumps(metrics, indent=2) + "\n").encode())
    plot_trajectory_top_down(folder / "trajectory.png", pred_T_world_cam, gt, folder.name)
    return metrics


def write_frame_diagnostics(
    folder: Path, module: OnlineAdaptationModule, scene
) -> tuple[list[str], list[list]]:
    """frames.csv and diagnostics.png of one finished scene (ground-truth steps where the scene
    has ground truth); returns the CSV's columns and rows."""
    records = module.frame_records
    gt_T_world_cam = getattr(scene, "ground_truth_T_world_cam", None)
    if gt_T_world_cam is not None:
        records = with_ground_truth_steps(records, gt_T_world_cam)
    learners = [learner.name for learner in module.strategy.updating_learners()]
    write_frames_csv(folder / "frames.csv", records, learners)
    plot_frame_diagnostics(folder / "diagnostics.png", records, learners, folder.name)
    return frames_table(records, learners)


def log_frame_diagnostics(
    loggers: list[Logger], folder: Path, columns: list[str], rows: list[list], step: int
) -> None:
    """The scene's frames.csv as a W&B table and its diagnostics.png as an image (the
    per-frame scalars reached every logger while the scene ran)."""
    for logger in loggers:
        if isinstance(logger, WandbLogger):
            key = f"scene/{folder.name}"
            logger.log_table(key=f"{key}/frames", columns=columns, data=rows, step=step)
            logger.log_image(
                key=f"{key}/diagnostics", images=[str(folder / "diagnostics.png")], step=step
            )


def _read_summary(output_dir: Path) -> list[dict]:
    path = output_dir / "summary.json"
    return json.loads(path.read_text())["scenes"] if path.exists() else []


def _write_summary(
    output_dir: Path, summary: list[dict], command: str | None, wall_seconds: float
) -> None:
    content = {
        "scenes": summary,
        "git": git_revision(),
        "command": command,
        "wall_seconds": wall_seconds,
    }
    text = json.dumps(content, indent=2) + "\n"
    atomic_write_bytes(output_dir / "summary.json", text.encode())
