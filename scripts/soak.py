"""Soak test: a long synthetic stream through the real deployment job, resident memory over time.

    python scripts/soak.py --scenes 6 --frames 500 --capacity 200 --json [overrides ...]

Deploys `--scenes` toy scenes of `--frames` frames each (different environments, so the replay
buffer keeps growing until its capacity) with `python train.py`'s code path
(`continual_slam.deploy.adapt.run_adaptation`), samples the process's resident set size every
`--interval` seconds from a background thread, and prints the timeline with the RSS at each
scene end. Once the buffer is full and every environment has had a scene (from then on the
generalizer's replay batch keeps its size) the RSS must stay flat: `growth_after_steady_mb` is the
RSS at the last scene's end minus that at the end of the scene where both first held.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from continual_slam.deploy.adapt import run_adaptation

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


def resident_mb() -> float:
    """The process's resident set size in MiB (from /proc/self/statm)."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * PAGE_BYTES / 2**20


def completed_scenes(run_dir: Path) -> int:
    """Scenes the run has finished so far (its summary.json is rewritten after each)."""
    try:
        return len(json.loads((run_dir / "summary.json").read_text())["scenes"])
    except (OSError, ValueError, KeyError):
        return 0


class RssSampler(threading.Thread):
    """Appends (seconds since start, RSS MiB, scenes completed) every `interval` seconds."""

    def __init__(self, interval: float, run_dir: Path) -> None:
        super().__init__(daemon=True)
        self.interval = interval
        self.run_dir = run_dir
        self.samples: list[tuple[float, float, int]] = []
        self.started_at = time.perf_counter()
        self._stopped = threading.Event()

    def run(self) -> None:
        while not self._stopped.is_set():
            self.sample()
            self._stopped.wait(self.interval)

    def sample(self) -> None:
        self.samples.append(
            (time.perf_counter() - self.started_at, resident_mb(), completed_scenes(self.run_dir))
        )

    def stop(self) -> None:
        self._stopped.set()
        self.join()
        self.sample()  # after the last scene


def soak_config(args: argparse.Namespace):
    overrides = [
        "stream=single",
        "dataset=toy",
        f"strategy={args.strategy}",
        "buffer=reservoir",
        f"buffer.capacity={args.capacity}",
        "logger=none",
        f"adaptation.update_cycles={args.cycles}",
        "trainer.enable_progress_bar=false",
        *args.overrides,
    ]
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    with open_dict(cfg):
        cfg.stream.scenes = [
            {
                **cfg.dataset,
                "num_frames": args.frames,
                "height": args.height,
                "width": args.width,
                "seed": scene,
                "environment": f"env{scene % args.environments}",
            }
            for scene in range(args.scenes)
        ]
    return cfg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--frames", type=int, default=500, help="frames per scene")
    parser.add_argument("--environments", type=int, default=3, help="distinct labels, cycled")
    parser.add_argument("--capacity", type=int, default=200, help="replay buffer capacity")
    parser.add_argument("--strategy", default="dual")
    parser.add_argument("--cycles", type=int, default=1, help="update cycles per frame")
    parser.add_argument("--height", type=int, default=32)
    parser.add_argument("--width", type=int, default=96)
    parser.add_argument("--interval", type=float, default=2.0, help="seconds between samples")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides of conf/train.yaml")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")

    cfg = soak_config(args)
    with tempfile.TemporaryDirectory(prefix="cslam-soak-") as folder:
        run_dir = Path(folder)
        sampler = RssSampler(args.interval, run_dir)
        sampler.start()
        with contextlib.redirect_stdout(sys.stderr):  # the job's table; stdout is the report
            summary = json.loads(run_adaptation(cfg, run_dir).read_text())["scenes"]
        sampler.stop()

    # The buffer holds one sample per adapted frame until it reaches capacity.
    adapted = 0
    full_after_scene = None
    for number, row in enumerate(summary):
        adapted += max(row["frames_used"] - 2, 0)
        if full_after_scene is None and adapted >= args.capacity:
            full_after_scene = number
    rss_at = [_rss_when_done(sampler.samples, count) for count in range(1, len(summary) + 1)]
    # Scene i replays one sample of every other environment seen before it (the pre-training
    # one included): the batch stops growing once all `environments` labels have had a scene.
    steady_after_scene = None
    if full_after_scene is not None and len(summary) > args.environments:
        steady_after_scene = max(full_after_scene, args.environments - 1)
    report = {
        "frames": args.scenes * args.frames,
        "capacity": args.capacity,
        "strategy": args.strategy,
        "update_cycles": args.cycles,
        "size": [args.height, args.width],
        "wall_seconds": sampler.samples[-1][0],
        "seconds_per_frame": [row["seconds_per_frame"] for row in summary],
        "rss_mb_at_scene_end": rss_at,
        "buffer_full_after_scene": full_after_scene,
        "peak_rss_mb": max(rss for _, rss, _ in sampler.samples),
        "steady_after_scene": steady_after_scene,
        "growth_after_steady_mb": None
        if steady_after_scene is None
        else rss_at[-1] - rss_at[steady_after_scene],
        "samples": sampler.samples,
    }
    if args.json:
        print(json.dumps(report))
    else:
        print(json.dumps({k: v for k, v in report.items() if k != "samples"}, indent=2))


def _rss_when_done(samples: list[tuple[float, float, int]], scenes: int) -> float | None:
    """The first RSS sample taken once `scenes` scenes were complete (None: none was)."""
    return next((rss for _, rss, done in samples if done >= scenes), None)


if __name__ == "__main__":
    main()
