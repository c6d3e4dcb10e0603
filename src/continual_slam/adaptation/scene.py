"""The online adaptation of one scene as plain code: one call per incoming frame.

    adaptation = SceneAdaptation(strategy, loss, slam, SceneInfo("s", "kitti_like"), options)
    adaptation.start()
    for frame in frames:
        outcome = adaptation.step(frame)      # used or why skipped, T_world_cam, depth, ...
    adaptation.end()

Nothing here knows Lightning: the batch job drives the same object from a LightningModule
(`continual_slam.lit.online.OnlineAdaptationModule`, whose backward pass and optimiser steps go
through Lightning's precision plugin), a live session (`continual_slam.deploy.session`) calls it
directly.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from continual_slam.adaptation.adaptive_cycles import CycleStopRule
from continual_slam.adaptation.asynchronous import PoseSnapshot, UpdateWorker
from continual_slam.adaptation.fast_path import FastPathOptions, FrameIndices, FrozenFeatureCache
from continual_slam.adaptation.frame_gate import MinDistanceGate
from continual_slam.adaptation.frames import UnreadableFrame
from continual_slam.adaptation.input_guard import InputGuard
from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.data.types import Frame, Triplet
from continual_slam.evaluation.depth_metrics import DepthScore
from continual_slam.evaluation.frame_diagnostics import CycleLosses, FrameRecord, step_motion
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.slam.base import SlamBackend
from continual_slam.strategies import ContinualStrategy, SceneInfo

log = logging.getLogger(__name__)

DepthScorer = Callable[[int, torch.Tensor], DepthScore | None]
"""Scores a predicted depth map (H, W) metres of the scene's frame index against its ground
truth (None where the frame has none)."""


FrameObserver = Callable[["SceneAdaptation", "FrameOutcome"], None]
"""Called after every frame's step with the adaptation and the frame's outcome (e.g. the overlay
video's recorder)."""


class UpdateCalls:
    """How an update cycle's backward pass and optimiser step are made: plain torch calls. The
    LightningModule that drives a SceneAdaptation replaces them with Lightning's (its precision
    plugin scales and unscales there)."""

    def backward(self, loss: torch.Tensor) -> None:
        loss.backward()

    def optimizer(self, learner):
        """What `.zero_grad()` and `.step()` are called on for `learner`."""
        return learner.optimizer


@dataclass
class FrameOutcome:
    """What one `SceneAdaptation.step` did with its frame.

    - `frame_index`: the frame's index in the scene; `used`: whether it entered the odometry,
      else `skip_reason` says why (`min_distance`, `bad_timestamp`, `bad_image`, `unreadable`).
    - `adapted`: whether the networks were updated on the triplet ending at this frame (in the
      asynchronous mode the updates come later: False at the step).
    - `T_world_cam`: (4, 4) the camera's pose in the scene's world frame as the SLAM backend
      estimates it now; `T_prev_cur`: (4, 4) the odometry's motion from the previous used frame
      (None for the scene's first used frame); both None for a skipped frame.
    - `depth`: (frame index, (H, W) metres) the odometry learner's last depth map, of the last
      adapted triplet's target frame (t-1), None before the first update.
    - `loop_closed`: whether the backend accepted a loop closure at this frame.
    - `record`: the frame's row of frames.csv (losses, timings, depth score).
    - `metrics`: the per-frame scalars handed to the loggers ({} for a skipped frame).
    """

    frame_index: int
    used: bool
    skip_reason: str | None
    adapted: bool
    T_world_cam: np.ndarray | None
    T_prev_cur: np.ndarray | None
    depth: tuple[int, torch.Tensor] | None
    loop_closed: bool
    record: FrameRecord
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        """Wall time of the frame's step (s); 0 for a skipped frame."""
        return self.record.step_seconds or 0.0


@dataclass
class FrameUpdate:
    """What one frame's update cycles give.

    T_prev_cur: the odometry learner's last-pass (4, 4) pose, None when it did not adapt or that
    pass faulted; metrics: per-learner scalars for the loggers; losses: first / last cycle loss
    per updating learner; median_depth_m: of the odometry learner's last-pass depth of the online
    triplet's target (t-1), None when it did not adapt; depth: that depth map, (frame index of
    t-1, (H, W) metres), or None.
    """

    T_prev_cur: np.ndarray | None
    metrics: dict[str, float]
    losses: dict[str, CycleLosses]
    median_depth_m: float | None
    depth: tuple[int, torch.Tensor] | None = None
    addon_counts: dict[str, int] = field(default_factory=dict)

    def fill(self, record: FrameRecord) -> None:
        record.losses = self.losses
        record.median_depth_m = self.median_depth_m
        record.addon_counts = self.addon_counts


class NumericalFaultError(RuntimeError):
    """Too many update steps in a row had a non-finite loss or gradient."""


class SceneAdaptation:
    """Runs a strategy over one scene, one `step(frame)` per incoming frame.

    `options` (AdaptationOptions, `continual_slam.adaptation.options`) hold every setting; the
    step uses update_cycles, min_distance_m, the fast path's, max_speed_mps,
    max_consecutive_faults, checkpoint_every_frames and asynchronous. Faulty input is handled by
    the InputGuard's documented policy (`continual_slam.adaptation.input_guard`); frames under
    the min-distance are skipped (their motion carried over). With three used frames (t-2, t-1,
    t) the strategy's learners are updated `update_cycles` times (see
    `continual_slam.strategies.base` for the hook order) and the odometry learner's pose
    (t-1 -> t) goes to the SLAM backend. The second used frame of a scene gets its pose from a
    forward pass without updates, the first defines the world frame.

    `start()` before the first frame (the strategy's scene start, the backend's reset), `end()`
    after the last (the strategy's scene end). The learners stay on the device they are on;
    frames are moved there. `loggers` (Lightning loggers, or anything with
    `log_metrics(metrics, step)`) get the per-frame scalars at a step that keeps counting across
    scenes (`stream_step_offset` + frames so far); `observers` are called after every frame's
    step. `updates`: how backward and the optimiser step are called (UpdateCalls: plain torch).

    The fast path (options.fast_path, default on) computes what frozen encoders and the images
    give once and reuses it across the update cycles, triplets and learners, bit-identically to
    the naive step (`continual_slam.adaptation.fast_path`); off recomputes everything in every
    cycle (the naive step); `fast_path=FastPathOptions(...)` picks single reuses instead.

    Numerical faults: an update whose loss or gradient is not finite is skipped before the
    optimiser step (weights and optimiser state stay as they were), counted in
    `nonfinite_updates` and logged; `max_consecutive_faults` such updates in a row stop the scene
    with NumericalFaultError (the state saved after the previous scene stays intact).

    Per-frame diagnostics: `frame_records` holds one FrameRecord per incoming frame (used or
    why skipped, step, speed, losses, median depth, wall time), from values the step computes
    anyway (`continual_slam.evaluation.frame_diagnostics` writes them). With a `depth_scorer`
    the odometry learner's depth of each adapted triplet's target is scored as it is predicted
    (a learner that does not adapt predicts it once, without gradients, for the score alone).

    In-scene checkpoints: with checkpoint_every_frames = K > 0, `on_checkpoint(adaptation)` is
    called after every K-th incoming frame; `scene_checkpoint()` is what the rest of the scene
    depends on besides the strategy's state_dict. One built with `resume=` such a checkpoint (and
    the strategy's state_dict loaded) continues the scene where it was taken, bit-identically;
    feed it the frames from `checkpoint["next_frame"]` on.

    Asynchronous mode (options.asynchronous.enabled, off by default): every frame's pose
    comes at once from a snapshot of the odometry PoseNet while a worker thread runs the update
    cycles behind, with a bounded lag (`continual_slam.adaptation.asynchronous`); poses from the
    update cycles are not used, backward and the optimiser step are plain torch calls in the
    worker, and a checkpoint first waits for the worker.
    """

    def __init__(
        self,
        strategy: ContinualStrategy,
        loss: SelfSupervisedLoss,
        slam: SlamBackend,
        scene: SceneInfo,
        options: AdaptationOptions | None = None,
        *,
        seed: int = 0,
        stream_step_offset: int = 0,
        on_checkpoint: Callable[[SceneAdaptation], None] | None = None,
        resume: dict | None = None,
        fast_path: FastPathOptions | None = None,
        depth_scorer: DepthScorer | None = None,
        loggers: Sequence = (),
        observers: Sequence[FrameObserver] = (),
    ) -> None:
        options = AdaptationOptions() if options is None else options
        checkpoint_every = options.checkpoint_every_frames
        if checkpoint_every and on_checkpoint is None:
            raise ValueError("adaptation.checkpoint_every_frames > 0 needs on_checkpoint")
        if resume is not None and resume.get("scene") != scene.name:
            raise ValueError(
                f"the checkpoint is of scene {resume.get('scene')!r}, not {scene.name!r}"
            )
        self.options = options
        self.max_consecutive_faults = options.max_consecutive_faults
        self.checkpoint_every = checkpoint_every
        self.on_checkpoint = on_checkpoint
        self.resume = resume
        self.strategy = strategy
        self.loss = loss
        self.slam = slam
        self.scene = scene
        self.loggers = list(loggers)
        self.observers = list(observers)
        self.updates = UpdateCalls()
        self.update_cycles = options.update_cycles
        self.stop_rule = CycleStopRule.from_options(options.adaptive_cycles)
        self.autocast_dtype = getattr(torch, options.autocast) if options.autocast else None
        names = {learner.name for learner in strategy.learners.values()}
        unknown = sorted(set(options.adaptive_cycles.learners or []) - names)
        if unknown:
            raise ValueError(
                f"adaptation.adaptive_cycles.learners names {unknown}, not learners of "
                f"{type(strategy).__name__} ({sorted(names)})"
            )
        self.gate = MinDistanceGate(options.min_distance_m)
        self.input_guard = InputGuard(options.max_speed_mps)
        self.noise_generator = torch.Generator().manual_seed(seed)
        self.stream_step_offset = stream_step_offset
        self.depth_scorer = depth_scorer
        fast_path = FastPathOptions.from_adaptation(options) if fast_path is None else fast_path
        self.fast_path = fast_path
        self.feature_cache = FrozenFeatureCache(loss, fast_path) if fast_path.caches else None
        self.window: deque[Frame] = deque(maxlen=3)
        self.window_distances_m: deque[float] = deque(maxlen=2)
        self.frames_total = 0
        self.frames_used = 0
        self.unreadable_frames: list[int] = []
        self.frame_records: list[FrameRecord] = []
        self.nonfinite_updates = 0
        self.consecutive_faults = 0
        self.seconds_adapting = 0.0
        self.seconds_in_slam = 0.0  # in the SLAM backend's add_frame
        self.asynchronous = options.asynchronous if options.asynchronous.enabled else None
        self._worker: UpdateWorker | None = None
        self._snapshot: PoseSnapshot | None = None
        self._clock: tuple[float, float] | None = None  # (wall, timestamp) of the first frame
        self._worker_updates: deque[tuple[int, FrameRecord, FrameUpdate]] = deque()
        self.pose_lags_frames: list[int] = []
        self.pose_latencies_s: list[float] = []
        self.frames_adapted_behind = 0
        self.seconds_waiting_for_updates = 0.0
        # (frame index, (H, W) metres): the odometry learner's last depth map, of the last
        # adapted triplet's target frame (t-1); what a live session shows
        self.last_depth: tuple[int, torch.Tensor] | None = None

    @property
    def device(self) -> torch.device:
        """Where the odometry learner's weights are (and frames are moved to)."""
        return next(self.strategy.odometry_learner().parameters()).device

    @property
    def frames_skipped(self) -> int:
        return self.frames_total - self.frames_used

    def start(self) -> None:
        """Before the scene's first frame: the strategy's scene start (or the checkpoint's
        scene state), the backend reset and given the odometry learner's networks."""
        self.gate.reset()
        self.input_guard.reset()
        self.window.clear()
        self.window_distances_m.clear()
        self.slam.reset()
        if self.resume is None:
            self.strategy.run_scene_start(self.scene)
        else:
            self.strategy.load_scene_state_dict(self.resume["strategy_scene"])
        odometry = self.strategy.odometry_learner()  # after on_scene_start: weights are reset
        self.slam.set_networks(odometry.depth_net, odometry.pose_net)
        if self.resume is not None:
            self._load_scene_checkpoint(self.resume)
        channels_last = self.fast_path.channels_last
        self.strategy.learners.to(
            memory_format=torch.channels_last if channels_last else torch.contiguous_format
        )
        if self.feature_cache is not None:  # frame indices restart; weights were replaced
            self.feature_cache.clear()
        if self.asynchronous is not None:
            # Used frames 1 and 2 have no triplet: the first one (3) has lag 1 by this count.
            self._snapshot = PoseSnapshot(odometry.pose_net, max(self.frames_used, 2))
            self._worker = UpdateWorker()
            self._clock = None

    def end(self) -> None:
        """After the scene's last frame: the worker's updates waited for, the strategy's scene
        end."""
        if self._worker is not None:
            self._wait_for_updates()
            self._worker.close()
            self._worker = None
        self.strategy.run_scene_end(self.scene)

    def step(self, frame: Frame | UnreadableFrame) -> FrameOutcome:
        """One incoming frame: guarded, gated, adapted on (with gradients, whatever the caller's
        grad mode), its pose to the backend; then the worker's finished updates logged and,
        every checkpoint_every_frames, on_checkpoint called. O(1) in the scene's length."""
        with torch.enable_grad():
            outcome = self._process(frame)
        for observer in self.observers:
            observer(self, outcome)
        if self._worker is not None:
            self._log_worker_updates()
        if self.checkpoint_every and self.frames_total % self.checkpoint_every == 0:
            if self._worker is not None:
                self._wait_for_updates()
            self.on_checkpoint(self)
        return outcome

    def _process(self, frame: Frame | UnreadableFrame) -> FrameOutcome:
        self.frames_total += 1
        record = FrameRecord(int(frame.index))
        self.frame_records.append(record)
        if isinstance(frame, UnreadableFrame):
            self.unreadable_frames.append(frame.index)
            record.skip_reason = "unreadable"
            record.timestamp_s = frame.timestamp_s
            return self._skipped(record)
        record.timestamp_s, record.speed_mps = float(frame.timestamp_s), float(frame.speed_mps)
        frame = self.input_guard.admit(frame)
        if frame is None:
            record.skip_reason = self.input_guard.last_skip_reason
            return self._skipped(record)
        record.speed_mps = float(frame.speed_mps)
        if self.asynchronous is not None and self.asynchronous.realtime:
            self._wait_for_camera(frame.timestamp_s)
        distance_m = self.gate.offer(frame)
        if distance_m is None:
            record.skip_reason = "min_distance"
            return self._skipped(record)
        record.driven_m = float(distance_m)
        self.frames_used += 1
        started = time.perf_counter()
        frame = frame.to(self.device)
        self.window.append(frame)
        if len(self.window) > 1:
            self.window_distances_m.append(distance_m)
        loops_before = self.slam.loops_accepted()
        if len(self.window) == 1:
            self._add_to_slam(frame, None)
            record.step_seconds = time.perf_counter() - started
            return self._used(record, None, {}, loops_before)
        metrics: dict[str, float] = {}
        if len(self.window) == 2:
            T_prev_cur = self._predict_pose(self.window[0].image[None], self.window[1].image[None])
        else:
            triplet = Triplet.from_frames(*self.window, distances_m=tuple(self.window_distances_m))
            frames = tuple(f.index for f in self.window)
            if self._worker is None:
                T_prev_cur, metrics = self._adapt(triplet, frames, record)
            else:
                T_prev_cur = self._adapt_behind(triplet, frames, started, record)
        self._add_to_slam(frame, T_prev_cur)
        record.step_seconds = time.perf_counter() - started
        self.seconds_adapting += record.step_seconds
        record.step_translation_m, record.step_rotation_deg = step_motion(T_prev_cur)
        metrics.update(_camera_metrics(record))
        metrics["adapt/frames_used"] = float(self.frames_used)
        if self._worker is None:
            metrics.update(_learning_metrics(record))
        self._log_metrics(metrics)
        return self._used(record, T_prev_cur, metrics, loops_before)

    def _skipped(self, record: FrameRecord) -> FrameOutcome:
        return FrameOutcome(
            record.frame_index,
            False,
            record.skip_reason,
            False,
            None,
            None,
            self.last_depth,
            False,
            record,
        )

    def _used(
        self,
        record: FrameRecord,
        T_prev_cur: np.ndarray | None,
        metrics: dict[str, float],
        loops_before: int,
    ) -> FrameOutcome:
        return FrameOutcome(
            frame_index=record.frame_index,
            used=True,
            skip_reason=None,
            adapted=bool(record.losses),
            T_world_cam=self.slam.latest_pose(),
            T_prev_cur=T_prev_cur,
            depth=self.last_depth,
            loop_closed=self.slam.loops_accepted() > loops_before,
            record=record,
            metrics=metrics,
        )

    def _add_to_slam(self, frame: Frame, T_prev_cur: np.ndarray | None) -> None:
        started = time.perf_counter()
        self.slam.add_frame(frame, T_prev_cur)
        self.seconds_in_slam += time.perf_counter() - started

    @torch.no_grad()
    def _predict_pose(self, earlier: torch.Tensor, later: torch.Tensor) -> np.ndarray:
        """(4, 4) T_prev_cur from the odometry learner's PoseNet alone; images (1, 3, H, W)."""
        if self._snapshot is not None:
            return self._snapshot.predict(earlier.to(self.device), later.to(self.device))[0]
        pose_net = self.strategy.odometry_learner().pose_net
        output = pose_net(earlier.to(self.device), later.to(self.device))
        return torch.linalg.inv(output.T_later_earlier[0]).double().cpu().numpy()

    def _adapt(
        self, online: Triplet, frames: FrameIndices, record: FrameRecord
    ) -> tuple[np.ndarray, dict[str, float]]:
        """Update cycles on the online triplet of the scene's frames `frames` (t-2, t-1, t),
        their losses and depth filled into the record; the odometry step T_prev_cur (4, 4) of
        frame t and the learners' metrics."""
        counted = self.strategy.addon_counters()
        update = self._update_learners(online, frames, self.updates)
        self.strategy.run_after_frame(online)
        update.addon_counts = _counts_since(counted, self.strategy.addon_counters())
        update.fill(record)
        self._score_depth(record, update.depth or self._predict_depth(online, frames))
        self.last_depth = update.depth or self.last_depth
        T_prev_cur = update.T_prev_cur
        if T_prev_cur is None:  # the odometry learner did not adapt (or its last pass faulted)
            T_prev_cur = self._predict_pose(online.target, online.later)
        return T_prev_cur, update.metrics

    @torch.no_grad()
    def _predict_depth(
        self, online: Triplet, frames: FrameIndices
    ) -> tuple[int, torch.Tensor] | None:
        """The odometry learner's depth of the triplet's target (frame t-1), only for scoring a
        learner that did not adapt (None without a depth_scorer)."""
        if self.depth_scorer is None:
            return None
        depth = self.strategy.odometry_learner().depth_net(online.target).depth
        return int(frames[1]), depth[0, 0].cpu()

    def _score_depth(self, record: FrameRecord, depth: tuple[int, torch.Tensor] | None) -> None:
        if self.depth_scorer is not None and depth is not None:
            record.depth_score = self.depth_scorer(*depth)

    def _update_learners(
        self, online: Triplet, frames: FrameIndices, updates: UpdateCalls
    ) -> FrameUpdate:
        """The update cycles of every updating learner on its batch of `online`, backward and
        the optimiser step through `updates` (plain torch calls in the worker thread)."""
        odometry = self.strategy.odometry_learner()
        T_prev_cur: np.ndarray | None = None
        median_depth_m: float | None = None
        depth: tuple[int, torch.Tensor] | None = None
        metrics: dict[str, float] = {}
        first_losses: dict[str, torch.Tensor] = {}
        losses: dict[str, CycleLosses] = {}
        learners = self.strategy.updating_learners()
        if self.feature_cache is not None:
            self.feature_cache.start_frame(frames, learners)
        for learner in learners:
            batch = self.strategy.run_prepare_batch(learner, online)
            optimizer = updates.optimizer(learner)
            features = None
            if self.feature_cache is not None:
                features = self.feature_cache.features(learner, batch, online, frames)
            rule = self.stop_rule
            stops_early = rule is not None and rule.applies_to(learner.name)
            steps, loss_before_step = 0, None
            for cycle in range(self.update_cycles):
                prediction = forward_triplet(
                    learner.depth_net,
                    learner.pose_net,
                    self.loss,
                    batch,
                    self.noise_generator,
                    features,
                    autocast_dtype=self.autocast_dtype,
                )
                extra = self.strategy.run_extra_loss(learner, batch, prediction)
                loss = prediction.terms.total + extra
                if cycle == 0:
                    first_losses[learner.name] = loss.detach()
                if stops_early:
                    loss_value = float(loss.detach())
                    if loss_before_step is not None and rule.should_stop(
                        loss_before_step, loss_value, steps
                    ):
                        break
                    loss_before_step = loss_value
                optimizer.zero_grad(set_to_none=True)
                updates.backward(loss)
                if not _finite_update(loss, learner):
                    optimizer.zero_grad(set_to_none=True)
                    self._count_fault(learner.name, frames)
                    continue
                self.consecutive_faults = 0
                self.strategy.run_after_backward(learner)
                optimizer.step()
                steps += 1
            if learner is odometry:
                T_prev_cur = prediction.T_prev_cur[0].detach().double().cpu().numpy()
                if not np.isfinite(T_prev_cur).all():  # the last pass was a skipped fault
                    T_prev_cur = None
                median_depth_m = _median(prediction.depth.depth[0])
                depth = (int(frames[1]), prediction.depth.depth[0, 0].detach().cpu())
            losses[learner.name] = CycleLosses(
                float(first_losses[learner.name]), float(loss.detach()), steps
            )
            metrics[f"adapt/{learner.name}/update_steps"] = float(steps)
            metrics[f"adapt/{learner.name}/photometric"] = float(
                prediction.terms.photometric.detach()
            )
            metrics[f"adapt/{learner.name}/batch_size"] = float(batch.batch_size)
        return FrameUpdate(T_prev_cur, metrics, losses, median_depth_m, depth)

    # --- asynchronous mode ---------------------------------------------------------------------

    def _adapt_behind(
        self, online: Triplet, frames: FrameIndices, arrived: float, record: FrameRecord
    ) -> np.ndarray:
        """The pose of frame t from the snapshot (waiting while its weights are more than
        max_lag_frames old), then the triplet handed to the worker; its losses and depth reach
        the record when the worker has finished them (`_log_worker_updates`)."""
        number = self.frames_used
        max_lag = self.asynchronous.max_lag_frames
        self.seconds_waiting_for_updates += self._worker.wait_for(
            lambda: number - self._snapshot.frame_number <= max_lag
        )
        T_prev_cur, weights_frame = self._snapshot.predict(online.target, online.later)
        self.pose_lags_frames.append(number - weights_frame)
        self.pose_latencies_s.append(time.perf_counter() - arrived)
        step = self.stream_step_offset + self.frames_total

        def update() -> None:
            counted = self.strategy.addon_counters()
            result = self._update_learners(online, frames, UpdateCalls())
            self.strategy.run_after_frame(online)
            result.addon_counts = _counts_since(counted, self.strategy.addon_counters())
            self._snapshot.refresh(self.strategy.odometry_learner().pose_net, number)
            self.frames_adapted_behind += 1
            result.metrics["adapt/pose_lag_frames"] = float(number - weights_frame)
            self._worker_updates.append((step, record, result))

        self._worker.submit(update)
        return T_prev_cur

    def _wait_for_camera(self, timestamp_s: float) -> None:
        """Sleep until the frame's time after the scene's first frame has passed (a live camera)."""
        now = time.perf_counter()
        if self._clock is None:
            self._clock = (now, timestamp_s)
            return
        due = self._clock[0] + (timestamp_s - self._clock[1])
        if due > now:
            time.sleep(due - now)

    def _wait_for_updates(self) -> None:
        self.seconds_waiting_for_updates += self._worker.drain()
        self._log_worker_updates()

    def _log_worker_updates(self) -> None:
        """Fill the worker's finished frames into their records and hand their metrics to the
        loggers at the frames' steps (from this thread)."""
        while self._worker_updates:
            step, record, update = self._worker_updates.popleft()
            update.fill(record)
            self._score_depth(record, update.depth)
            self.last_depth = update.depth or self.last_depth
            metrics = {**update.metrics, **_learning_metrics(record)}
            for logger in self.loggers:
                logger.log_metrics(metrics, step=step)

    def async_summary(self) -> dict:
        """The asynchronous mode's figures for metrics.json ({} when synchronous). There the
        scene's seconds_per_frame is the camera thread's time per used frame (pacing excluded,
        waits for the worker included)."""
        if self.asynchronous is None:
            return {}
        lags = np.asarray(self.pose_lags_frames or [0])
        latencies = np.asarray(self.pose_latencies_s or [0.0])
        return {
            "asynchronous": True,
            "max_lag_frames": self.asynchronous.max_lag_frames,
            "pose_lag_frames_mean": float(lags.mean()),
            "pose_lag_frames_max": int(lags.max()),
            "pose_latency_s_median": float(np.median(latencies)),
            "pose_latency_s_max": float(latencies.max()),
            "frames_adapted": self.frames_adapted_behind,
            "frames_not_adapted": len(self.pose_lags_frames) - self.frames_adapted_behind,
            "seconds_waiting_for_updates": self.seconds_waiting_for_updates,
        }

    # --- in-scene checkpoints ------------------------------------------------------------------

    def scene_checkpoint(self) -> dict:
        """The scene's progress beyond the strategy's state_dict (plain values and tensors)."""
        return {
            "scene": self.scene.name,
            "next_frame": self.frames_total,
            "frames_used": self.frames_used,
            "unreadable_frames": list(self.unreadable_frames),
            "frame_records": [record.to_dict() for record in self.frame_records],
            "nonfinite_updates": self.nonfinite_updates,
            "consecutive_faults": self.consecutive_faults,
            "seconds_adapting": self.seconds_adapting,
            "seconds_in_slam": self.seconds_in_slam,
            "window": [frame.to_dict() for frame in self.window],
            "window_distances_m": list(self.window_distances_m),
            "gate": self.gate.state_dict(),
            "input_guard": self.input_guard.state_dict(),
            "noise_generator": self.noise_generator.get_state(),
            "torch_rng": torch.get_rng_state(),
            "strategy_scene": self.strategy.scene_state_dict(),
            "slam": self.slam.state_dict(),
        }

    def _load_scene_checkpoint(self, state: dict) -> None:
        self.frames_total = int(state["next_frame"])
        self.frames_used = int(state["frames_used"])
        self.unreadable_frames = [int(i) for i in state["unreadable_frames"]]
        self.frame_records = [FrameRecord.from_dict(r) for r in state["frame_records"]]
        self.nonfinite_updates = int(state["nonfinite_updates"])
        self.consecutive_faults = int(state["consecutive_faults"])
        self.seconds_adapting = float(state["seconds_adapting"])
        self.seconds_in_slam = float(state.get("seconds_in_slam", 0.0))
        self.window.extend(Frame.from_dict(frame).to(self.device) for frame in state["window"])
        self.window_distances_m.extend(float(d) for d in state["window_distances_m"])
        self.gate.load_state_dict(state["gate"])
        self.input_guard.load_state_dict(state["input_guard"])
        self.noise_generator.set_state(state["noise_generator"])
        torch.set_rng_state(state["torch_rng"])
        self.slam.load_state_dict(state["slam"])

    def _count_fault(self, learner_name: str, frames: FrameIndices) -> None:
        self.nonfinite_updates += 1
        self.consecutive_faults += 1
        log.warning(
            "non-finite loss or gradient for %s on frames %s: update skipped (%d in a row)",
            learner_name,
            frames,
            self.consecutive_faults,
        )
        if self.consecutive_faults >= self.max_consecutive_faults:
            raise NumericalFaultError(
                f"scene {self.scene.name}: {self.consecutive_faults} updates in a row had a "
                f"non-finite loss or gradient (last on frames {frames}, learner "
                f"{learner_name}); stopped. The weights were never stepped with them, and the "
                "state saved after the previous scene is intact"
            )

    def _log_metrics(self, metrics: dict[str, float]) -> None:
        # Loggers get a step that keeps counting across scenes (frames_total restarts per scene).
        step = self.stream_step_offset + self.frames_total
        for logger in self.loggers:
            logger.log_metrics(metrics, step=step)


def _camera_metrics(record: FrameRecord) -> dict[str, float]:
    """A used frame's per-frame scalars known once its pose is (`adapt/...`)."""
    values = {
        "adapt/speed_mps": record.speed_mps,
        "adapt/driven_m": record.driven_m,
        "adapt/step_translation_m": record.step_translation_m,
        "adapt/step_rotation_deg": record.step_rotation_deg,
        "adapt/step_seconds": record.step_seconds,
    }
    return {key: float(value) for key, value in values.items()}


def _counts_since(before: dict[str, int], now: dict[str, int]) -> dict[str, int]:
    """How much each add-on counter rose."""
    return {key: now[key] - before.get(key, 0) for key in now}


def _learning_metrics(record: FrameRecord) -> dict[str, float]:
    """A frame's per-frame scalars from its update cycles (none when it was not adapted on)."""
    metrics = {}
    for name, losses in record.losses.items():
        metrics[f"adapt/{name}/loss_first_cycle"] = losses.first
        metrics[f"adapt/{name}/loss_last_cycle"] = losses.last
    if record.median_depth_m is not None:
        metrics["adapt/median_depth_m"] = record.median_depth_m
    if record.depth_score is not None:
        metrics["adapt/depth_abs_rel"] = record.depth_score.metric["abs_rel"]
        metrics["adapt/depth_abs_rel_median_scaled"] = record.depth_score.median_scaled["abs_rel"]
    return metrics


def _median(values: torch.Tensor) -> float:
    """The lower median of all elements, as torch.median gives it; a partial sort on the CPU
    (about 40x faster than torch.median there for a 192x640 depth map)."""
    flat = values.detach().reshape(-1).cpu().numpy()
    k = (flat.size - 1) // 2
    return float(np.partition(flat, k)[k])


def _finite_update(loss: torch.Tensor, learner) -> bool:
    """Whether the loss and every gradient of the learner's trainable parameters are finite."""
    if not bool(torch.isfinite(loss)):
        return False
    grads = [p.grad for p in learner.parameters() if p.grad is not None]
    if not grads:
        return True
    return bool(torch.isfinite(torch.stack(torch._foreach_norm(grads))).all())
