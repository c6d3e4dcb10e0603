"""Timing the real online step (the path `python train.py` runs) on synthetic frames.

The strategy, loss, SLAM backend and trainer are built from the composed `conf/train.yaml` as
`continual_slam.deploy.adapt` builds them; one toy scene (`continual_slam.data.toy.ToyScene`)
is deployed under a Lightning Trainer, with `replay` other environments already in the buffer.
A callback times every adapted frame (the frame's `training_step`: replay mixing, the update
cycles, the odometry step). `scripts/benchmark.py` is the command line.
"""

from __future__ import annotations

import gc
import os
import resource
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import lightning as L
import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig, open_dict

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.adaptation.options import AsynchronousOptions
from continual_slam.allocator import fix_mmap_threshold
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets
from continual_slam.deploy.adapt import build_adaptation_loss, build_strategy
from continual_slam.deploy.build import build_trainer
from continual_slam.deploy.config_schema import adaptation_options
from continual_slam.deploy.stream import Deployment, adapt_scene
from continual_slam.strategies import ContinualStrategy

ENVIRONMENT = "bench"

# the per-frame losses the online module logs for every adapting learner
_LOSS_KEYS = ("/loss_first_cycle", "/loss_last_cycle")
_STEPS_KEY = "/update_steps"  # the optimiser steps a learner took on the frame


class MemoryLogger(Logger):
    """Keeps every logged metrics dict in memory, in order: `history` is [(step, metrics)]."""

    def __init__(self) -> None:
        super().__init__()
        self.history: list[tuple[int | None, dict[str, float]]] = []

    @property
    def name(self) -> str:
        return "memory"

    @property
    def version(self) -> int:
        return 0

    def log_hyperparams(self, params, *args, **kwargs) -> None:
        """Hyperparameters are not kept."""

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        self.history.append((step, dict(metrics)))


class FrameTimer(L.Callback):
    """Wall-clock seconds of every training step that ran update cycles (an adapted frame)."""

    def __init__(self) -> None:
        self.seconds: list[float] = []
        self._started = 0.0
        self._used_before = 0

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        _synchronize(module.device)
        self._used_before = module.adaptation.frames_used
        self._started = time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        _synchronize(module.device)
        elapsed = time.perf_counter() - self._started
        adaptation = module.adaptation
        if adaptation.frames_used > self._used_before and len(adaptation.window) == 3:
            self.seconds.append(elapsed)


class AdaptedFrameIntervals(L.Callback):
    """Seconds from the end of the previous training step to the end of each adapted one (a
    frame that ran update cycles): the step, Lightning's work around it and reading the frame."""

    def __init__(self) -> None:
        self.seconds: list[float] = []
        self._last_end: float | None = None

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        now = time.perf_counter()
        if module.adaptation.frame_records[-1].losses and self._last_end is not None:
            self.seconds.append(now - self._last_end)
        self._last_end = now


def timing_trainer(callback: L.Callback):
    """A TrainerFactory of plain CPU Trainers (no logger, checkpoints or progress bar) that
    carry `callback`, for the benchmarks' batch-job runs."""

    def make(label: str) -> L.Trainer:
        return L.Trainer(
            accelerator="cpu",
            max_epochs=1,
            logger=False,
            callbacks=[callback],
            enable_checkpointing=False,
            enable_progress_bar=False,
            enable_model_summary=False,
        )

    return make


def _synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


@dataclass
class OnlineRun:
    """One deployment of the bench scene.

    seconds: per adapted frame, warm-up included; steps: (N, 4, 4) odometry T_prev_cur of the
    adapted frames; losses: (N, L) last-cycle loss of each updating learner per adapted frame;
    peak_rss_mb: the process's peak resident memory during the run (MiB); replay_environments:
    how many other environments the buffer held (0 without a buffer); update_steps: per adapted
    frame the optimiser steps per updating learner (their mean; c unless adaptive cycles stop
    early).
    """

    seconds: list[float]
    steps: np.ndarray
    losses: np.ndarray
    peak_rss_mb: float
    replay_environments: int
    peak_gpu_mb: float | None = None
    asynchronous: dict | None = None
    update_steps: list[float] | None = None


def compose_benchmark_config(
    conf_dir: str | Path,
    strategy: str,
    height: int,
    width: int,
    cycles: int,
    device: str = "cpu",
    overrides: list[str] | None = None,
) -> DictConfig:
    """`conf/train.yaml` composed for one toy scene of the given size (no pre-training, no
    experiment logger); an offline strategy's after-scene training is switched off, since only
    the per-frame step is timed."""
    with initialize_config_dir(config_dir=str(Path(conf_dir).resolve()), version_base="1.3"):
        cfg = compose(
            config_name="train",
            overrides=[
                f"strategy={strategy}",
                "dataset=toy",
                "stream=single",
                "slam=odometry",
                "logger=none",
                f"trainer={'gpu' if device == 'cuda' else 'cpu'}",
                f"adaptation.update_cycles={cycles}",
                f"dataset.height={height}",
                f"dataset.width={width}",
                *(overrides or []),
            ],
        )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
        if "offline_steps" in cfg.strategy:
            cfg.strategy.offline_steps = 0
    return cfg


def bench_scene(cfg: DictConfig, num_frames: int, seed: int = 0) -> ToyScene:
    """The toy scene that is deployed, its frames rendered up front (not timed)."""
    scene = ToyScene(
        num_frames=num_frames,
        height=cfg.dataset.height,
        width=cfg.dataset.width,
        seed=seed,
        environment=ENVIRONMENT,
    )
    for index in range(len(scene)):
        scene[index]
    return scene


def fill_replay(strategy: ContinualStrategy, cfg: DictConfig, environments: int) -> int:
    """Put two triplets of each of `environments` other toy environments into the strategy's
    buffer (none when it has no buffer); returns the number of environments added."""
    if strategy.buffer is None:
        return 0
    for e in range(environments):
        scene = ToyScene(
            num_frames=4,
            height=cfg.dataset.height,
            width=cfg.dataset.width,
            seed=100 + e,
            environment=f"replay_{e}",
        )
        for triplet in SceneTriplets([scene]):
            strategy.add_to_buffer(triplet, scene.environment)
    return environments


def run_online(
    cfg: DictConfig,
    scene: ToyScene,
    replay: int,
    fast_path: FastPathOptions,
    asynchronous: AsynchronousOptions | None = None,
) -> OnlineRun:
    """Build the strategy (seeded, so every call starts from the same weights and buffer) and
    deploy it on `scene` under a Lightning Trainer; returns timings and results."""
    gc.collect()  # the previous run's objects must not count towards this run's peak memory
    # synchronous unless asked: the config's asynchronous node is not what is benchmarked
    options = replace(adaptation_options(cfg), asynchronous=asynchronous or AsynchronousOptions())
    if options.mmap_threshold_bytes is not None:
        fix_mmap_threshold(options.mmap_threshold_bytes)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    strategy = build_strategy(cfg)
    replay_environments = fill_replay(strategy, cfg, replay)
    timer, logger = FrameTimer(), MemoryLogger()
    cuda = cfg.trainer.accelerator == "gpu"
    if cuda:
        torch.cuda.reset_peak_memory_stats()
    _reset_peak_rss()
    with tempfile.TemporaryDirectory(prefix="cslam-bench-") as output_dir:

        def make_trainer(label: str) -> L.Trainer:
            return build_trainer(
                cfg.trainer,
                Path(output_dir),
                logger=logger,
                callbacks=[timer],
                max_epochs=1,
                max_steps=-1,
                enable_checkpointing=False,
            )

        deployment = Deployment(
            strategy,
            build_adaptation_loss(cfg),
            instantiate(cfg.slam),
            options,
            seed=int(cfg.seed),
            loggers=[logger],
            trainer=make_trainer,
        )
        module, _ = adapt_scene(deployment, scene, fast_path=fast_path)
    peak_rss_mb = _peak_rss_mb()
    _, T_world_cam = module.slam.odometry_trajectory()
    steps = np.linalg.inv(T_world_cam[:-1]) @ T_world_cam[1:]
    adapted = [m for _, m in logger.history if any(k.endswith(_LOSS_KEYS) for k in m)]
    loss_keys = sorted(k for k in adapted[0] if k.endswith(_LOSS_KEYS)) if adapted else []
    return OnlineRun(
        seconds=timer.seconds,
        steps=steps[-len(timer.seconds) :] if timer.seconds else steps[:0],
        losses=np.array([[m[k] for k in loss_keys] for m in adapted], dtype=np.float64).reshape(
            len(adapted), len(loss_keys)
        ),
        peak_rss_mb=peak_rss_mb,
        replay_environments=replay_environments,
        peak_gpu_mb=torch.cuda.max_memory_allocated() / 2**20 if cuda else None,
        asynchronous=module.async_summary() or None,
        update_steps=[
            float(np.mean([v for k, v in m.items() if k.endswith(_STEPS_KEY)]))
            for m in adapted
            if any(k.endswith(_STEPS_KEY) for k in m)
        ],
    )


def _reset_peak_rss() -> None:
    """Reset the kernel's peak-RSS mark (VmHWM) of this process, where Linux allows it."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:  # not allowed here: the peak then covers the whole process so far
        return


def _peak_rss_mb() -> float:
    try:
        status = Path("/proc/self/status").read_text().splitlines()
    except OSError:  # no procfs: the lifetime peak
        status = []
    for line in status:
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


@dataclass
class Timing:
    """seconds_per_frame is the median over the timed frames (after each run's warm-up) of all
    repeats, timed_frames their number."""

    seconds_per_frame: float
    min: float
    max: float
    peak_rss_mb: float
    timed_frames: int
    peak_gpu_mb: float | None = None
    update_steps_mean: float | None = None  # per learner and timed frame

    @classmethod
    def of(cls, runs: list[OnlineRun], warmup: int) -> Timing:
        timed = [s for run in runs for s in run.seconds[warmup:]]
        if not timed:
            raise ValueError(f"no frame left to time after {warmup} warm-up frames")
        gpu = [run.peak_gpu_mb for run in runs if run.peak_gpu_mb is not None]
        steps = [s for run in runs for s in (run.update_steps or [])[warmup:]]
        return cls(
            seconds_per_frame=statistics.median(timed),
            min=min(timed),
            max=max(timed),
            peak_rss_mb=max(run.peak_rss_mb for run in runs),
            timed_frames=len(timed),
            peak_gpu_mb=max(gpu) if gpu else None,
            update_steps_mean=float(np.mean(steps)) if steps else None,
        )

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


def differences(a: OnlineRun, b: OnlineRun) -> dict[str, float]:
    """Largest absolute differences of the odometry steps and losses of two runs, and how many
    loss values were compared (0 would make the loss difference vacuous)."""
    return {
        "max_abs_pose_diff": float(np.abs(a.steps - b.steps).max(initial=0.0)),
        "max_abs_loss_diff": float(np.abs(a.losses - b.losses).max(initial=0.0)),
        "losses_compared": int(a.losses.size),
    }


def parse_fast_path(text: str) -> FastPathOptions:
    """`default`, `none` (the naive step), or a comma list of the FastPathOptions fields to
    switch on (all others off)."""
    if text == "default":
        return FastPathOptions()
    if text == "none":
        return FastPathOptions.naive()
    names = [n.strip() for n in text.split(",") if n.strip()]
    known = set(asdict(FastPathOptions()))
    unknown = sorted(set(names) - known)
    if unknown:
        raise ValueError(f"unknown fast-path options {unknown}; known: {sorted(known)}")
    return FastPathOptions(**{name: name in names for name in known})


#: the candidates switched on one after the other for `ladder`
LADDER = (
    "encoder_features",
    "encoder_features,across_triplets",
    "encoder_features,across_triplets,share_between_learners",
    "encoder_features,across_triplets,share_between_learners,identity_errors",
    "encoder_features,across_triplets,share_between_learners,identity_errors,split_replay",
    "encoder_features,across_triplets,share_between_learners,identity_errors,split_replay,"
    "channels_last",
)


def benchmark(
    cfg: DictConfig,
    frames: int,
    warmup: int,
    replay: int,
    fast_path: FastPathOptions,
    compare_naive: bool = False,
    ladder: bool = False,
    repeats: int = 1,
    asynchronous: AsynchronousOptions | None = None,
) -> dict:
    """The JSON-ready report: the fast path's timing and, with compare_naive, the naive path's
    with the speed-up and the largest differences; ladder adds one entry per cumulative
    candidate of LADDER. Every path runs `repeats` times, interleaved (naive, ladder, fast), in
    this process, so that a change of the machine's load hits all of them alike. With
    `asynchronous` the fast path runs in the asynchronous mode (the others stay synchronous):
    its seconds per frame are then the camera thread's (pacing included) and `asynchronous`
    reports pose latency, lag and the frames adapted on."""
    scene = bench_scene(cfg, num_frames=2 + warmup + frames)
    variants: dict[str, FastPathOptions] = {}
    if compare_naive or ladder:
        variants["naive"] = FastPathOptions.naive()
    if ladder:
        variants.update({text: parse_fast_path(text) for text in LADDER})
    variants["fast"] = fast_path
    runs: dict[str, list[OnlineRun]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, reuses in variants.items():
            mode = asynchronous if name == "fast" else None
            runs[name].append(run_online(cfg, scene, replay, reuses, mode))
    fast = runs["fast"][0]
    report: dict = {
        "strategy": str(cfg.strategy._target_).rsplit(".", 1)[-1],
        "height": int(cfg.dataset.height),
        "width": int(cfg.dataset.width),
        "cycles": int(cfg.adaptation.update_cycles),
        "replay_environments": fast.replay_environments,
        "frames": frames,
        "warmup": warmup,
        "repeats": repeats,
        "device": "cuda" if cfg.trainer.accelerator == "gpu" else "cpu",
        "threads": torch.get_num_threads(),
        "fast_path": asdict(fast_path),
        **Timing.of(runs["fast"], warmup).to_dict(),
    }
    if asynchronous is not None:
        report["asynchronous"] = fast.asynchronous
    if "naive" in runs:
        naive = Timing.of(runs["naive"], warmup)
        report["naive"] = naive.to_dict()
        report["speedup_vs_naive"] = naive.seconds_per_frame / report["seconds_per_frame"]
        report.update(differences(fast, runs["naive"][0]))
    if ladder:
        report["ladder"] = []
        for text in LADDER:
            rung = Timing.of(runs[text], warmup)
            report["ladder"].append(
                {
                    "options": text,
                    **rung.to_dict(),
                    "speedup_vs_naive": naive.seconds_per_frame / rung.seconds_per_frame,
                    **differences(runs[text][0], runs["naive"][0]),
                }
            )
    report["load_average"] = list(os.getloadavg())
    return report
