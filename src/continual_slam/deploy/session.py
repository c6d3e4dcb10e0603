"""A live session: frames handed over one at a time, poses back at once.

    slam = ContinualSLAM.from_config(["strategy=dual"], output_dir=Path("runs/live"))
    slam.start_scene("kitti_like", K, image_size=(96, 320))
    for image_rgb, timestamp_s, speed_mps in camera:
        result = slam.step(image_rgb, timestamp_s, speed_mps)   # result.T_world_cam, ...
    slam.end_scene()          # the scene's folder and the state theta_i, as train.py writes them
    slam.close()

The session runs the batch job's own per-scene code (`scene_module` and `fit_scene`: the
OnlineAdaptationModule under a Lightning Trainer) in a greenlet on the caller's thread: `step()`
switches into the Trainer's loop with its frame and the loop switches back when it asks for the
next one. No second thread runs torch: a second OpenMP thread pool, even an idle one, makes
libgomp throttle the spinning of the working pool's threads once the process has more of them
than CPUs, and each step slows by 10-50 % (scripts/benchmark_session.py measures the session
against the batch job). The session writes through the same `RunWriter` and state files as
`run_stream`; so a scene fed frame by frame gives `train.py`'s trajectory bit for bit
(tests/deploy/test_session.py), and a session continues the state of a batch run (`init_state`,
or the same run folder) and back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import greenlet
import numpy as np
import torch
from torch.utils.data import IterableDataset

from continual_slam.data.resize import ImageFit
from continual_slam.data.types import Frame
from continual_slam.deploy.outputs import RunWriter
from continual_slam.deploy.stream import (
    Deployment,
    SceneEnd,
    apply_memory_options,
    cpu_trainer,
    finish_scene,
    fit_scene,
    overlay_callbacks,
    remove_interrupted_writes,
    restore_run_state,
    scene_folder_name,
    scene_module,
)
from continual_slam.errors import ConfigError
from continual_slam.lit.online import OnlineAdaptationModule, UnreadableFrame
from continual_slam.lit.options import AdaptationOptions
from continual_slam.run_fingerprint import (
    RunFingerprint,
    check_fingerprint,
    has_resumable_state,
)
from continual_slam.run_lock import acquire_run_folder, release_run_folder
from continual_slam.strategies import SceneInfo

_END_OF_SCENE = object()
_NEXT_FRAME = object()  # what the scene's loop sends to step() when it wants the next frame


@dataclass
class StepResult:
    """What one `step()` did with its frame.

    - `frame_index`: the frame's position in the scene (0, 1, ...).
    - `used`: whether the frame entered the odometry; else `skip_reason` says why
      (`min_distance`, `bad_timestamp`, `bad_image`, `unreadable`).
    - `adapted`: whether the networks were updated on the triplet ending at this frame.
    - `T_world_cam`: (4, 4) the camera pose in the scene's world frame (the first used frame's
      camera; KITTI convention) as the SLAM backend estimates it now, None for a skipped frame.
    - `T_prev_cur`: (4, 4) the odometry's motion from the previous used frame, None for a
      skipped frame and for the scene's first used one.
    - `depth_m`: (H, W) depth in metres at the networks' resolution, of frame
      `depth_frame_index`: the target of the last triplet adapted on (the previous used frame
      of an adapted step); None before the first update.
    - `loop_closed`: whether the SLAM backend accepted a loop closure at this step.
    - `seconds`: wall time of the step.
    """

    frame_index: int
    used: bool
    skip_reason: str | None
    adapted: bool
    T_world_cam: np.ndarray | None
    T_prev_cur: np.ndarray | None
    depth_m: np.ndarray | None
    depth_frame_index: int | None
    loop_closed: bool
    seconds: float


@dataclass
class LiveScene:
    """A scene whose frames arrive through `step()`: its name, environment and camera.

    K_native: (3, 3) intrinsics of the incoming images; fit: how they reach the networks' size
    (its native_size is the incoming images' (H, W)); ground_truth_T_world_cam: optional
    (N, 4, 4) poses of the frames to come (a recorded video's), for the scene's metrics;
    times_s: the timestamps handed over so far."""

    scene_name: str
    environment: str
    K_native: torch.Tensor
    fit: ImageFit
    ground_truth_T_world_cam: np.ndarray | None = None
    speed_source_description: str = "step() argument"
    recorded_times_s: list[float] = field(default_factory=list)

    @property
    def times_s(self) -> np.ndarray:
        return np.asarray(self.recorded_times_s, dtype=np.float64)

    @property
    def K(self) -> torch.Tensor:
        return self.fit.intrinsics(self.K_native).float()

    def frame(
        self, index: int, image: np.ndarray, timestamp_s: float, speed_mps: float | None
    ) -> Frame | UnreadableFrame:
        """The Frame as the datasets' loaders make it, or an UnreadableFrame for an image of
        another size than the scene's (skipped and counted, as a loader's corrupt image)."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(
                f"step() takes (H, W, 3) uint8 RGB images, got {image.dtype} {image.shape}"
            )
        if tuple(image.shape[:2]) != tuple(self.fit.native_size):
            self.recorded_times_s.append(float(timestamp_s))
            return UnreadableFrame(
                index,
                f"image {index} is {image.shape[1]}x{image.shape[0]}, the scene's images are "
                f"{self.fit.native_size[1]}x{self.fit.native_size[0]}",
                float(timestamp_s),
            )
        self.recorded_times_s.append(float(timestamp_s))
        rgb = self.fit.image(image.astype(np.float32) / np.float32(255.0))
        return Frame(
            image=torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).clamp(0, 1),
            K=self.K,
            timestamp_s=float(timestamp_s),
            speed_mps=float("nan") if speed_mps is None else float(speed_mps),
            index=index,
        )


def _switch(target: greenlet.greenlet, *value):
    """Switch to `target` with `value` (none: start it) and return what is sent back; torch's
    thread-local grad mode, which the caller and the Trainer's loop share on one thread, is kept
    on each side."""
    grad_enabled = torch.is_grad_enabled()
    try:
        return target.switch(*value)
    finally:
        torch.set_grad_enabled(grad_enabled)


class _HandedOverFrames(IterableDataset):
    """The frames `step()` hands over, in order, until the scene ends.

    Asking for the next frame switches from the Trainer's loop (the scene's greenlet) back to
    `step()`, which has then had its frame fully processed. It has a length (an upper bound,
    `max_frames`) so that Lightning does not fetch a frame ahead of the one it processes (it
    prefetches only from iterables of unknown length)."""

    def __init__(self, max_frames: int, caller: greenlet.greenlet) -> None:
        self.max_frames = max_frames
        self.caller = caller

    def __iter__(self):
        while (item := _switch(self.caller, _NEXT_FRAME)) is not _END_OF_SCENE:
            yield item

    def __len__(self) -> int:
        return self.max_frames


def refuse_in_scene_checkpoints(options: AdaptationOptions) -> None:
    """A session takes no in-scene checkpoints: it cannot replay a scene's frames after a
    restart (its state is saved at every end_scene)."""
    if options.checkpoint_every_frames:
        raise ConfigError(
            "adaptation.checkpoint_every_frames: a live session cannot replay a scene's frames "
            "after a restart, so it takes no in-scene checkpoints; set it to 0 (the session "
            "saves its state at every end_scene)"
        )


class ContinualSLAM:
    """Continual SLAM on frames as they arrive; see the module docstring.

    output_dir: the run folder (as train.py's): per-scene folders, summary.json, state/. With
    saved state there the session continues it; else `init_state` (another run's state folder)
    replaces the strategy's state. `fingerprint`: the settings that change results, saved with
    the first state; saved state made with others is refused naming the keys, unless
    `force_resume` (continual_slam.run_fingerprint). Use a session from one thread (the one
    that starts its scenes).
    """

    def __init__(
        self,
        deployment: Deployment,
        output_dir: Path,
        init_state: Path | None = None,
        fingerprint: RunFingerprint | None = None,
        force_resume: bool = False,
    ) -> None:
        refuse_in_scene_checkpoints(deployment.options)
        self.deployment = deployment
        self.output_dir = Path(output_dir)
        self.state_dir = self.output_dir / "state"
        apply_memory_options(deployment.options)
        acquire_run_folder(self.output_dir)  # until close() (continual_slam.run_lock)
        try:
            remove_interrupted_writes(self.output_dir)
            self._fingerprint_update = (
                None
                if fingerprint is None
                else check_fingerprint(self.state_dir, fingerprint, force_resume)
            )
            resuming = has_resumable_state(self.state_dir)
            self.progress = restore_run_state(
                deployment.strategy, self.state_dir, init_state, deployment.start_step
            )
        except BaseException:
            release_run_folder(self.output_dir)
            raise
        self.writer = RunWriter(
            self.output_dir,
            deployment.loggers,
            deployment.figures,
            self.progress.completed_scenes,
            resuming,
        )
        self._scene: LiveScene | None = None
        self._frames: _HandedOverFrames | None = None
        self._module: OnlineAdaptationModule | None = None
        self._loop: greenlet.greenlet | None = None
        self._wall_s = 0.0
        self._frame_count = 0
        self._loops = 0
        self._closed = False

    @classmethod
    def from_config(
        cls,
        overrides: list[str] | None = None,
        output_dir: Path = Path("outputs/live"),
        config_dir: Path | None = None,
    ) -> ContinualSLAM:
        """The session of `python train.py <overrides>`'s config (its strategy, pre-training,
        loss, backend, options and loggers; its stream is not used). config_dir: the folder of
        train.yaml (default: this checkout's conf/)."""
        from continual_slam.deploy.adapt import deployment_from_config, resume_forced
        from continual_slam.deploy.config_schema import adaptation_options
        from continual_slam.deploy.fingerprint import config_fingerprint
        from continual_slam.deploy.job_config import job_config
        from continual_slam.deploy.preflight import check_before_work

        with job_config(overrides or [], Path(output_dir), config_dir) as (composed, choices):
            # resolved while Hydra's node is set; the stream and dataset are not the session's
            cfg = check_before_work(composed, choices=choices)
        refuse_in_scene_checkpoints(adaptation_options(cfg))  # before any pre-training
        init_state = cfg.get("init_state")
        force_resume = resume_forced(cfg)
        # the stream is not the session's: its scenes come from start_scene()
        fingerprint = config_fingerprint(cfg, also_neutral=("stream", "dataset"))
        # refused before the pre-training; checked again under the lock
        check_fingerprint(Path(output_dir) / "state", fingerprint, force_resume)
        deployment = deployment_from_config(cfg, Path(output_dir))
        return cls(
            deployment,
            output_dir,
            Path(str(init_state)) if init_state else None,
            fingerprint,
            force_resume,
        )

    # --- scenes ----------------------------------------------------------------------------

    def start_scene(
        self,
        environment: str,
        intrinsics: np.ndarray,
        image_size: tuple[int, int],
        native_size: tuple[int, int] | None = None,
        name: str | None = None,
        fit: str = "resize",
        ground_truth_T_world_cam: np.ndarray | None = None,
        max_frames: int = 10**9,
        speed_source: str = "step() argument",
    ) -> None:
        """Begin a scene of `environment` (the replay buffer's label).

        intrinsics: (3, 3) in pixels of the incoming images, which are `native_size` (H, W;
        default: image_size); image_size: (H, W) the networks see, reached by `fit` ("resize"
        or "crop", as the datasets' loaders); name: the scene's (default `live_NN`);
        ground_truth_T_world_cam: (N, 4, 4) poses of the frames to come, when known (a
        recorded video's), for the scene's metrics; max_frames: the most frames it may take;
        speed_source: where step()'s speeds come from, for metrics.json (e.g. a file's name)."""
        self._check_open()
        if self._scene is not None:
            raise RuntimeError(f"scene {self._scene.scene_name!r} is still running: end_scene()")
        index = len(self.progress.completed_scenes)
        size = (int(image_size[0]), int(image_size[1]))
        self._scene = LiveScene(
            scene_name=name or f"live_{index:02d}",
            environment=str(environment),
            K_native=torch.as_tensor(np.asarray(intrinsics, dtype=np.float64)),
            fit=ImageFit(tuple(native_size or size), size, fit),
            ground_truth_T_world_cam=ground_truth_T_world_cam,
            speed_source_description=str(speed_source),
        )
        info = SceneInfo(
            name=self._scene.scene_name, environment=self._scene.environment, index=index
        )
        self._module = scene_module(self.deployment, info, logger_step=self.progress.logger_step)
        self._frames = _HandedOverFrames(max_frames, caller=greenlet.getcurrent())
        self._frame_count = 0
        self._loops = 0
        callbacks = overlay_callbacks(  # the overlay frame is written before step() returns
            self.deployment,
            self.output_dir / "scenes" / scene_folder_name(index, self._scene),
            self._scene,
        )
        make = self.deployment.trainer or cpu_trainer(
            self.output_dir, self.deployment.loggers, progress_bar=False
        )

        deployment = replace(self.deployment, trainer=make)
        module, frames, label = self._module, self._frames, scene_folder_name(index, self._scene)

        def run() -> float:
            return fit_scene(deployment, module, frames, label, num_workers=0, callbacks=callbacks)

        self._loop = greenlet.greenlet(run)
        self._resume(expect_end=False)  # the Trainer's set-up, up to the first frame

    def step(
        self, image: np.ndarray, timestamp_s: float, speed_mps: float | None = None
    ) -> StepResult:
        """Process one (H, W, 3) uint8 RGB image taken at `timestamp_s` (s) while the robot moved
        at `speed_mps` (None: no reading; the last valid one is used, and counted)."""
        self._check_open()
        if self._scene is None:
            raise RuntimeError("no scene is running: start_scene() first")
        started = time.perf_counter()
        frame = self._scene.frame(self._frame_count, image, timestamp_s, speed_mps)
        self._frame_count += 1
        self._resume(frame, expect_end=False)
        module = self._module
        record = module.frame_records[-1]
        T_world_cam = T_prev_cur = None
        if record.used:
            T_world_cam = module.slam.trajectory()[1][-1]
            _, odometry = module.slam.odometry_trajectory()
            if len(odometry) > 1:
                T_prev_cur = np.linalg.inv(odometry[-2]) @ odometry[-1]
        loops = int(module.slam.summary().get("loops_accepted", 0))
        loop_closed, self._loops = loops > self._loops, loops
        depth_frame_index, depth = module.last_depth or (None, None)
        return StepResult(
            frame_index=frame.index,
            used=record.used,
            skip_reason=record.skip_reason,
            adapted=bool(record.losses),
            T_world_cam=T_world_cam,
            T_prev_cur=T_prev_cur,
            depth_m=None if depth is None else depth.numpy().copy(),  # the caller's own
            depth_frame_index=depth_frame_index,
            loop_closed=loop_closed,
            seconds=time.perf_counter() - started,
        )

    def end_scene(self) -> dict:
        """Finish the scene: its folder (trajectory, metrics, diagnostics), summary.json and the
        state theta_i; returns the scene's metrics."""
        self._check_open()
        if self._scene is None:
            raise RuntimeError("no scene is running")
        self._wall_s = self._resume(_END_OF_SCENE, expect_end=True)
        module, scene = self._module, self._scene
        self._forget_scene()
        folder_name = scene_folder_name(len(self.progress.completed_scenes), scene)
        end = SceneEnd(
            self.writer,
            self.state_dir,
            self.progress,
            write_summary=lambda: self.writer.write_summary(None, self._wall_s),
            record_fingerprint=self._record_fingerprint_once,
        )
        return finish_scene(self.deployment, end, folder_name, module, scene, self._wall_s)

    def _record_fingerprint_once(self) -> None:
        """With the session's first state: the settings, where new."""
        if self._fingerprint_update is not None:
            self._fingerprint_update.save(self.state_dir)
            self._fingerprint_update = None

    def close(self) -> None:
        """End a running scene (writing it and the state) and the loggers, and give back the
        run folder's lock. Final: later start_scene, step and end_scene raise; a second close
        does nothing."""
        if self._closed:
            return
        try:
            if self._scene is not None:
                self.end_scene()
            self.writer.finish()
        finally:
            self._closed = True
            release_run_folder(self.output_dir)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(
                f"the session on {self.output_dir} is closed: open a new one on the folder to "
                "continue its run"
            )

    def _resume(self, *value, expect_end: bool):
        """Hand `value` to the scene's loop (none: start it) and run it until it wants the next
        frame (or, with `expect_end`, until it ends: its wall seconds are returned). Its error is
        raised here, and the scene is then over (the state of the last finished scene stays)."""
        try:
            answer = _switch(self._loop, *value)
        except BaseException:
            self._forget_scene()
            raise
        if self._loop.dead != expect_end:
            self._forget_scene()
            raise RuntimeError(
                "the scene's loop ended before its end_scene()"
                if not expect_end
                else "the scene's loop asked for a frame after its end"
            )
        return answer

    def _forget_scene(self) -> None:
        self._scene = self._frames = self._module = self._loop = None
