"""Deploying a strategy over a stream of scenes, from Python objects alone:

    deployment = Deployment(strategy, SelfSupervisedLoss(automask=False), OdometryBackend())
    summary_path = run_stream(deployment, [scene_a, scene_b], Path("runs/mine"))

Per scene: a `SceneAdaptation` (the plain per-frame step) driven by an `OnlineAdaptationModule`
under a Lightning Trainer adapts on every incoming frame,
the `RunWriter` writes the scene's folder, then the state theta_i goes to `state/` (resumable:
a run folder that already holds state continues with the next unfinished scene, inside it from
`state/scene_checkpoint.pt` when `options.checkpoint_every_frames` > 0). `python train.py` builds
the same objects from its config (`continual_slam.deploy.adapt.run_adaptation`).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import lightning as L
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import Logger
from torch.utils.data import DataLoader, IterableDataset

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.adaptation.frames import SceneFrames
from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.adaptation.scene import DepthScorer, FrameObserver, SceneAdaptation
from continual_slam.allocator import fix_mmap_threshold, release_free_heap
from continual_slam.atomic_io import remove_stale_temporaries
from continual_slam.deploy.console import SceneProgressBar
from continual_slam.deploy.depth_evaluation import (
    DepthEvaluation,
    DepthForgetting,
    load_heldout_frames,
    scene_depth_scorer,
)
from continual_slam.deploy.frame_image_recorder import FrameImageRecorder
from continual_slam.deploy.outputs import RunWriter
from continual_slam.deploy.overlay_recorder import OverlayRecorder
from continual_slam.lit.online import OnlineAdaptationModule
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.run_fingerprint import (
    FingerprintUpdate,
    RunFingerprint,
    check_fingerprint,
    has_resumable_state,
)
from continual_slam.run_lock import run_folder_lock
from continual_slam.run_state import (
    SCENE_CHECKPOINT_FILE,
    SceneCheckpoint,
    StreamProgress,
    load_run_state,
    load_scene_checkpoint,
    remove_scene_checkpoint,
    save_run_state,
    save_scene_checkpoint,
    sync_progress_file,
)
from continual_slam.slam.base import SlamBackend
from continual_slam.strategies import ContinualStrategy, SceneInfo

if TYPE_CHECKING:  # viser is imported only when a run shows the live viewer
    from continual_slam.viewer.live import LiveViewer

log = logging.getLogger(__name__)

TrainerFactory = Callable[[str], L.Trainer]
"""Builds the Trainer of one scene; the argument is the progress bar's label."""


@dataclass
class Deployment:
    """Everything a stream runs with.

    - `strategy`: with its learners' initial weights (pre-trained or not) and its buffer.
    - `loss`: the online updates' loss.
    - `slam`: the backend that turns poses into the trajectory (one instance for the stream,
      reset at each scene start).
    - `options`: see AdaptationOptions.
    - `seed`: scene i's module draws its noise from seed + i.
    - `loggers`: Lightning loggers (W&B, CSV).
    - `trainer`: a TrainerFactory (None: one CPU process, `cpu_trainer`).
    - `device`: where a live session, which runs no Trainer, puts the learners (torch's name).
    - `start_step`: the loggers' step before the first frame (e.g. the pre-training steps).
    - `overlay_video`: write each scene's overlay.mp4 (input, depth, path so far;
      `continual_slam.evaluation.overlay`).
    - `frame_images`: write each used frame's input and depth picture under the scene's
      frames/, for `cslam view` (`continual_slam.evaluation.frame_images`).
    - `viewer`: a live viewer (`continual_slam.viewer.live.LiveViewer`) that draws each scene
      as its frames arrive, or None.
    - `figures`: draw each scene's trajectory.png, diagnostics.png and map.png and the run's
      summary.png and depth_forgetting.png (`outputs.RunWriter`).
    - `depth`: how depth is scored against the scenes' ground truth, per frame and on
      held-out frames (`continual_slam.deploy.depth_evaluation`).
    """

    strategy: ContinualStrategy
    loss: SelfSupervisedLoss
    slam: SlamBackend
    options: AdaptationOptions = field(default_factory=AdaptationOptions)
    seed: int = 0
    loggers: list[Logger] = field(default_factory=list)
    trainer: TrainerFactory | None = None
    device: str = "cpu"
    start_step: int = 0
    overlay_video: bool = False
    frame_images: bool = False
    viewer: LiveViewer | None = None
    figures: bool = True
    depth: DepthEvaluation = field(default_factory=DepthEvaluation)


def cpu_trainer(
    output_dir: Path | None, loggers: list[Logger], progress_bar: bool = True
) -> TrainerFactory:
    """One CPU process, one epoch over the scene, logging every 10 frames; Lightning's files
    under `output_dir` (None: the working directory)."""

    def make(label: str) -> L.Trainer:
        return L.Trainer(
            accelerator="cpu",
            devices=1,
            max_epochs=1,
            max_steps=-1,
            log_every_n_steps=10,
            logger=loggers or False,
            enable_checkpointing=False,
            enable_model_summary=False,
            enable_progress_bar=progress_bar,
            callbacks=[SceneProgressBar(label)] if progress_bar else [],
            default_root_dir=None if output_dir is None else str(output_dir),
        )

    return make


def frame_observers(deployment: Deployment, scene_folder: Path, scene) -> list[FrameObserver]:
    """A scene's frame observers: the OverlayRecorder when the deployment writes overlay
    videos, the FrameImageRecorder when it writes frame pictures, the live viewer's."""
    observers: list[FrameObserver] = []
    if deployment.overlay_video:
        truth = getattr(scene, "ground_truth_T_world_cam", None)
        observers.append(OverlayRecorder(scene_folder, truth))
    if deployment.frame_images:
        observers.append(FrameImageRecorder(scene_folder))
    if deployment.viewer is not None:
        observers.append(deployment.viewer.observer(Path(scene_folder).name))
    return observers


def scene_folder_name(index: int, scene) -> str:
    """`NN_<environment>_<scene>`: the scene's folder under scenes/ and its name in the state."""
    return f"{index:02d}_{scene.environment}_{scene.scene_name}"


def run_stream(
    deployment: Deployment,
    scenes: Sequence,
    output_dir: Path,
    command: str | None = None,
    init_state: Path | None = None,
    started_at: float | None = None,
    heldout_scenes: Sequence = (),
    fingerprint: RunFingerprint | None = None,
    force_resume: bool = False,
) -> Path:
    """Deploy over `scenes` (each with scene_name, environment, len and frames by index, and
    optionally ground_truth_T_world_cam, times_s and ground-truth depth); returns the path of
    summary.json.

    `heldout_scenes` (one per environment, with ground-truth depth, never deployed on): the
    learners' depth is scored on their frames before the first scene and after each
    (summary.json's `depth_forgetting`, depth_forgetting.png).

    A run folder with saved state resumes it; otherwise `init_state` (another run's state
    folder) replaces the strategy's state. Nothing is saved before the first scene has run
    (an in-scene checkpoint or its end), so a run that fails earlier leaves no state to resume.
    `fingerprint` (the settings that change results, `continual_slam.run_fingerprint`) is saved
    with the first state; a resume with another one is refused naming the keys, unless
    `force_resume`. `command` is
    recorded in summary.json with the wall time since `started_at` (a time.perf_counter()
    reading; default: this call's start, so a caller counts its own preparation in).

    The call holds the run folder's lock (continual_slam.run_lock: another process on it is
    refused) and first deletes the temporary files that writes killed half-way left there."""
    call_started = time.perf_counter() if started_at is None else started_at
    output_dir = Path(output_dir)
    with run_folder_lock(output_dir):
        remove_interrupted_writes(output_dir)
        update = None
        if fingerprint is not None:
            update = check_fingerprint(output_dir / "state", fingerprint, force_resume)
        return _run_stream(
            deployment,
            scenes,
            output_dir,
            command,
            init_state,
            call_started,
            heldout_scenes,
            update,
        )


def remove_interrupted_writes(output_dir: Path) -> None:
    """Delete (and log) the temporary files that writes killed half-way left in a run folder;
    only while holding its lock (continual_slam.run_lock)."""
    stale = remove_stale_temporaries(output_dir)
    if stale:
        log.info(
            "removed %d temporary file(s) that interrupted writes left in %s: %s",
            len(stale),
            output_dir,
            ", ".join(str(path.relative_to(output_dir)) for path in stale),
        )


def _run_stream(
    deployment: Deployment,
    scenes: Sequence,
    output_dir: Path,
    command: str | None,
    init_state: Path | None,
    call_started: float,
    heldout_scenes: Sequence,
    fingerprint_update: FingerprintUpdate | None,
) -> Path:
    strategy, options = deployment.strategy, deployment.options
    apply_memory_options(options)
    # Eval mode is deliberate: batch norm keeps its running statistics during adaptation.
    warnings.filterwarnings("ignore", message=r"Found \d+ module\(s\) in eval mode")
    state_dir = output_dir / "state"
    fresh = not has_resumable_state(state_dir)
    progress = restore_run_state(strategy, state_dir, init_state, deployment.start_step)
    checkpoint = _valid_scene_checkpoint(state_dir, progress)
    if checkpoint is not None:
        progress = checkpoint.progress  # its logger step, where no scene was finished before
        strategy.load_state_dict(checkpoint.strategy_state)
        log.info(
            "resuming scene %s at frame %d",
            checkpoint.scene_folder,
            checkpoint.module_state["next_frame"],
        )
    if deployment.trainer is None:
        deployment = replace(deployment, trainer=cpu_trainer(output_dir, deployment.loggers))
    writer = RunWriter(
        output_dir, deployment.loggers, deployment.figures, progress.completed_scenes, not fresh
    )

    def record_fingerprint_once() -> None:
        """With this call's first saved state: the settings, where new (a fresh start's, a
        forced resume's)."""
        nonlocal fingerprint_update
        if fingerprint_update is not None:
            fingerprint_update.save(state_dir)
            fingerprint_update = None

    forgetting = None
    if heldout_scenes:
        heldout = load_heldout_frames(heldout_scenes, deployment.depth.heldout_frames)
        forgetting = DepthForgetting(heldout, deployment.depth, writer.depth_forgetting_rows)
        resumed = bool(progress.completed_scenes) or checkpoint is not None
        if not forgetting.rows and resumed:  # a resumed run's rows come from summary.json
            log.warning(
                "%s holds no depth-forgetting rows from the run's start: not tracked", output_dir
            )
            forgetting = None
        elif not forgetting.rows:  # before the first scene, persisted at once for a resume
            forgetting.add_row("start", strategy.seen_environments, strategy)
            writer.write_summary(command, time.perf_counter() - call_started, forgetting)
    for index in range(len(scenes)):
        scene = scenes[index]
        folder_name = scene_folder_name(index, scene)
        if index < len(progress.completed_scenes):
            if progress.completed_scenes[index] != folder_name:
                raise ValueError(
                    f"{state_dir}: the saved state finished scene "
                    f"{progress.completed_scenes[index]!r} at position {index}, but the stream "
                    f"now has {folder_name!r} there; use a new run folder"
                )
            continue
        log.info("scene %d/%d: %s", index + 1, len(scenes), folder_name)
        resume = None
        if checkpoint is not None:
            if checkpoint.scene_folder != folder_name:
                raise ValueError(
                    f"{state_dir / SCENE_CHECKPOINT_FILE} is inside scene "
                    f"{checkpoint.scene_folder!r}, but the stream now has {folder_name!r} there; "
                    "use a new run folder"
                )
            resume, checkpoint = checkpoint.module_state, None

        def save_checkpoint(adaptation: SceneAdaptation, folder_name=folder_name) -> None:
            record_fingerprint_once()
            save_scene_checkpoint(
                state_dir,
                SceneCheckpoint(
                    strategy.state_dict(), progress, folder_name, adaptation.scene_checkpoint()
                ),
            )

        adaptation, wall_s = adapt_scene(
            deployment,
            scene,
            index,
            label=f"scene {index + 1}/{len(scenes)} {folder_name}",
            logger_step=progress.logger_step,
            resume=resume,
            on_checkpoint=save_checkpoint if options.checkpoint_every_frames else None,
            observers=frame_observers(deployment, output_dir / "scenes" / folder_name, scene),
        )

        def summarise(folder_name=folder_name, scene=scene) -> None:
            if forgetting is not None:
                forgetting.add_row(folder_name, [str(scene.environment)], strategy)
            writer.write_summary(command, time.perf_counter() - call_started, forgetting)

        finish_scene(
            deployment,
            SceneEnd(writer, state_dir, progress, summarise, record_fingerprint_once),
            folder_name,
            adaptation,
            scene,
            wall_s,
        )
    writer.finish(forgetting)
    return output_dir / "summary.json"


def apply_memory_options(options: AdaptationOptions) -> None:
    """The allocator setting of `options` (`mmap_threshold_bytes`), before a run's first scene."""
    if options.mmap_threshold_bytes is not None:
        fix_mmap_threshold(options.mmap_threshold_bytes)


@dataclass
class SceneEnd:
    """Where a finished scene goes: the run's writer, state folder and progress, how the run
    writes its summary, and how it records its settings with its first state."""

    writer: RunWriter
    state_dir: Path
    progress: StreamProgress
    write_summary: Callable[[], None]
    record_fingerprint: Callable[[], None]


def finish_scene(
    deployment: Deployment,
    end: SceneEnd,
    folder_name: str,
    adaptation: SceneAdaptation,
    scene,
    wall_s: float,
) -> dict:
    """The end of a scene, the same for `run_stream` and the live session: its folder, the
    summary, then the state theta_i (the summary first: a kill in between runs the scene again,
    RunWriter), the in-scene checkpoint removed, the buffer's dropped samples purged and, with
    `release_heap_after_scene`, the free heap given back. Returns the scene's metrics."""
    strategy, progress = deployment.strategy, end.progress
    step = progress.logger_step + adaptation.frames_total
    metrics = end.writer.write_scene(folder_name, adaptation, scene, wall_s, step)
    end.write_summary()
    progress.completed_scenes.append(folder_name)
    progress.logger_step = step
    end.record_fingerprint()
    save_run_state(end.state_dir, strategy.state_dict(), progress)
    remove_scene_checkpoint(end.state_dir)
    if strategy.buffer is not None:
        strategy.buffer.purge()
    if deployment.options.release_heap_after_scene:
        release_free_heap()
    return metrics


def adapt_scene(
    deployment: Deployment,
    scene,
    index: int = 0,
    *,
    label: str | None = None,
    logger_step: int = 0,
    resume: dict | None = None,
    on_checkpoint: Callable[[SceneAdaptation], None] | None = None,
    fast_path: FastPathOptions | None = None,
    callbacks: list[Callback] | None = None,
    observers: Sequence[FrameObserver] = (),
) -> tuple[SceneAdaptation, float]:
    """Adapt on one scene (the stream's `index`-th) under a Lightning Trainer, writing nothing;
    returns the finished adaptation (trajectory, records, counts) and the wall time of the fit.

    resume: an adaptation's scene_checkpoint() to continue from (the strategy's state loaded);
    fast_path: single reuses instead of the options' (the benchmarks' ladder); callbacks: added
    to the scene's Trainer; observers: called after every frame's step."""
    info = SceneInfo(name=str(scene.scene_name), environment=str(scene.environment), index=index)
    adaptation = scene_adaptation(
        deployment,
        info,
        logger_step=logger_step,
        resume=resume,
        on_checkpoint=on_checkpoint,
        fast_path=fast_path,
        depth_scorer=scene_depth_scorer(scene, deployment.depth),
        observers=observers,
    )
    first_index = 0 if resume is None else int(resume["next_frame"])
    frames = SceneFrames(scene, first_index)
    label = label or scene_folder_name(index, scene)
    wall_s = fit_scene(deployment, adaptation, frames, label, callbacks=callbacks)
    return adaptation, wall_s


def scene_adaptation(
    deployment: Deployment,
    info: SceneInfo,
    *,
    logger_step: int = 0,
    resume: dict | None = None,
    on_checkpoint: Callable[[SceneAdaptation], None] | None = None,
    fast_path: FastPathOptions | None = None,
    depth_scorer: DepthScorer | None = None,
    observers: Sequence[FrameObserver] = (),
) -> SceneAdaptation:
    """The per-frame step of the scene `info` (its noise seeded with seed + info.index), logging
    to the deployment's loggers; depth_scorer: scores its depth per frame
    (`depth_evaluation.scene_depth_scorer`)."""
    return SceneAdaptation(
        deployment.strategy,
        deployment.loss,
        deployment.slam,
        info,
        deployment.options,
        seed=deployment.seed + info.index,
        stream_step_offset=logger_step,
        on_checkpoint=on_checkpoint,
        resume=resume,
        fast_path=fast_path,
        depth_scorer=depth_scorer,
        loggers=deployment.loggers,
        observers=observers,
    )


def fit_scene(
    deployment: Deployment,
    adaptation: SceneAdaptation,
    frames: IterableDataset,
    label: str,
    callbacks: list[Callback] | None = None,
) -> float:
    """Run `adaptation` over `frames` (an iterable of Frame, with a length) in an
    OnlineAdaptationModule under the deployment's Trainer, with `callbacks` added; returns the
    wall time."""
    make_trainer = deployment.trainer or cpu_trainer(None, deployment.loggers)
    trainer = make_trainer(label)
    trainer.callbacks.extend(callbacks or [])
    loader = DataLoader(frames, batch_size=None, num_workers=deployment.options.num_workers)
    started = time.perf_counter()
    trainer.fit(OnlineAdaptationModule(adaptation), train_dataloaders=loader)
    return time.perf_counter() - started


def restore_run_state(
    strategy: ContinualStrategy, state_dir: Path, init_state: Path | None, start_step: int
) -> StreamProgress:
    """The progress to continue from, with the strategy's state loaded: the run folder's own
    state, else `init_state`'s (progress from zero); else the strategy as given (nothing
    saved)."""
    saved = load_run_state(state_dir)
    if saved is not None:
        strategy_state, progress = saved
        strategy.load_state_dict(strategy_state)
        log.info("resuming %s after %d scenes", state_dir, len(progress.completed_scenes))
        if sync_progress_file(state_dir, progress):  # killed between strategy.pt and it
            log.info("%s/progress.json brought up to the state's progress", state_dir)
        return progress
    if init_state is not None:
        source = Path(init_state).expanduser()
        saved = load_run_state(source)
        if saved is None:
            raise FileNotFoundError(f"init_state {source} holds no saved state")
        strategy.load_state_dict(saved[0])
        log.info("starting from the state in %s", source)
        return StreamProgress()
    return StreamProgress(logger_step=start_step)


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
