"""A live session: frames handed over one at a time, poses back at once.

    slam = ContinualSLAM.from_config(["strategy=dual"], output_dir=Path("runs/live"))
    slam.start_scene("kitti_like", K, image_size=(96, 320))
    for image_rgb, timestamp_s, speed_mps in camera:
        result = slam.step(image_rgb, timestamp_s, speed_mps)   # result.T_world_cam, ...
    slam.end_scene()          # the scene's folder and the state theta_i, as train.py writes them
    slam.close()

`step()` calls the batch job's own per-frame step (`continual_slam.adaptation.scene`, which the
batch job drives from a LightningModule) directly on the caller's thread: no Trainer, no second
thread (in the asynchronous mode the step's own worker runs the updates), and its cost does not
grow with the scene. A session therefore runs no Lightning callbacks or precision plugin: its
device is the deployment's `device` (`trainer.accelerator` of a config) and mixed precision is
`adaptation.autocast`. The session writes through the same `RunWriter`, scene end and state files
as `run_stream`; so a scene fed frame by frame gives `train.py`'s trajectory bit for bit
(tests/deploy/test_session.py), and a session continues the state of a batch run (`init_state`,
or the same run folder) and back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from continual_slam.adaptation.frames import UnreadableFrame
from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.adaptation.scene import SceneAdaptation
from continual_slam.data.resize import ImageFit
from continual_slam.data.types import Frame
from continual_slam.deploy.outputs import RunWriter
from continual_slam.deploy.stream import (
    Deployment,
    SceneEnd,
    apply_memory_options,
    finish_scene,
    frame_observers,
    remove_interrupted_writes,
    restore_run_state,
    scene_adaptation,
    scene_folder_name,
)
from continual_slam.errors import ConfigError
from continual_slam.run_fingerprint import (
    RunFingerprint,
    check_fingerprint,
    has_resumable_state,
)
from continual_slam.run_lock import acquire_run_folder, release_run_folder
from continual_slam.strategies import SceneInfo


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
        self._adaptation: SceneAdaptation | None = None
        self._scene_started = 0.0  # time.perf_counter() at start_scene
        self._scenes_seconds = 0.0  # this session's finished scenes (its call time in summary)
        self._frame_count = 0
        self._max_frames = 0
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
        self.deployment.strategy.learners.to(self.deployment.device)
        adaptation = scene_adaptation(
            self.deployment,
            info,
            logger_step=self.progress.logger_step,
            observers=frame_observers(  # the overlay frame is written before step() returns
                self.deployment,
                self.output_dir / "scenes" / scene_folder_name(index, self._scene),
                self._scene,
            ),
        )
        self._scene_started = time.perf_counter()
        self._frame_count = 0
        self._max_frames = int(max_frames)
        try:
            adaptation.start()
        except BaseException:
            self._forget_scene()
            raise
        self._adaptation = adaptation

    def step(
        self, image: np.ndarray, timestamp_s: float, speed_mps: float | None = None
    ) -> StepResult:
        """Process one (H, W, 3) uint8 RGB image taken at `timestamp_s` (s) while the robot moved
        at `speed_mps` (None: no reading; the last valid one is used, and counted). An error of
        the step ends the scene (the state of the last finished scene stays)."""
        self._check_open()
        if self._scene is None:
            raise RuntimeError("no scene is running: start_scene() first")
        if self._frame_count >= self._max_frames:
            raise RuntimeError(
                f"scene {self._scene.scene_name!r} has taken its max_frames={self._max_frames} "
                "frames: end_scene()"
            )
        started = time.perf_counter()
        frame = self._scene.frame(self._frame_count, image, timestamp_s, speed_mps)
        self._frame_count += 1
        try:
            outcome = self._adaptation.step(frame)
        except BaseException:
            self._forget_scene()
            raise
        depth_frame_index, depth = outcome.depth or (None, None)
        return StepResult(
            frame_index=outcome.frame_index,
            used=outcome.used,
            skip_reason=outcome.skip_reason,
            adapted=outcome.adapted,
            T_world_cam=None if outcome.T_world_cam is None else outcome.T_world_cam.copy(),
            T_prev_cur=None if outcome.T_prev_cur is None else outcome.T_prev_cur.copy(),
            depth_m=None if depth is None else depth.numpy().copy(),  # the caller's own
            depth_frame_index=depth_frame_index,
            loop_closed=outcome.loop_closed,
            seconds=time.perf_counter() - started,
        )

    def end_scene(self) -> dict:
        """Finish the scene: its folder (trajectory, metrics, diagnostics), summary.json and the
        state theta_i; returns the scene's metrics."""
        self._check_open()
        if self._scene is None:
            raise RuntimeError("no scene is running")
        adaptation, scene = self._adaptation, self._scene
        self._forget_scene()
        adaptation.end()
        wall_s = time.perf_counter() - self._scene_started
        self._scenes_seconds += wall_s
        session_s = self._scenes_seconds
        folder_name = scene_folder_name(len(self.progress.completed_scenes), scene)
        end = SceneEnd(
            self.writer,
            self.state_dir,
            self.progress,
            write_summary=lambda: self.writer.write_summary(None, session_s),
            record_fingerprint=self._record_fingerprint_once,
        )
        metrics = finish_scene(self.deployment, end, folder_name, adaptation, scene, wall_s)
        for logger in self.deployment.loggers:  # what a Trainer does at the end of its fit
            logger.save()
        return metrics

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
            for logger in self.deployment.loggers:
                logger.finalize("success")
        finally:
            self._closed = True
            if self.deployment.viewer is not None:
                self.deployment.viewer.close()
            release_run_folder(self.output_dir)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(
                f"the session on {self.output_dir} is closed: open a new one on the folder to "
                "continue its run"
            )

    def _forget_scene(self) -> None:
        self._scene = self._adaptation = None
