"""What one scene of experiment=protocol_long costs at 32x96 and at 48x160, and what the whole
protocol would then take on this machine's two cores.

    python scripts/long_scene_size.py --frames 40 [--table DIR]

Per size and strategy (dual, expert, general, fixed): the first replicate's k1 scene (a
kitti_like_cruising instance) deployed from random weights (the step's cost does not depend on
them) over its first `--frames` frames, its frames rendered before the clock starts; the time
per used frame is the median interval between the ends of consecutive frames' steps (the
step, Lightning's work around it, reading the next frame), after three warm-up frames. The
projection: every strategy deploys 8 scenes per replicate (the protocol's prefix tree: 6
runs), 500 frames each, times the replicates, spread over two cores by the fan-out (one unit
per replicate x strategy), plus the pre-training, which is not timed here. Alternates the sizes per
strategy so a change of the machine's load hits both. `--table DIR` writes DIR/table.json.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import lightning as L
from benchmarking import timing_trainer
from hydra.utils import instantiate

from continual_slam.deploy.adapt import deployment_from_config
from continual_slam.deploy.job_config import job_config
from continual_slam.deploy.stream import adapt_scene
from continual_slam.evaluation.protocol.replicates import replicates
from continual_slam.evaluation.table_result import script_command, write_table_result

SIZES = ((32, 96), (48, 160))
STRATEGIES = ("dual", "expert", "general", "fixed")
SCENES_PER_STRATEGY = 8  # per replicate: c -> k1, r1 -> k1, k1 -> r1, k1 -> k2, ..., see the docs
CORES = 2


class UsedFrameIntervals(L.Callback):
    """Seconds from the end of the previous training step to the end of each used frame's (the
    step, Lightning's work around it and reading the frame); `fixed` adapts on none, so the
    adapted frames alone would leave it out."""

    def __init__(self) -> None:
        self.seconds: list[float] = []
        self._last_end: float | None = None

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        now = time.perf_counter()
        if module.adaptation.frame_records[-1].skip_reason is None and self._last_end:
            self.seconds.append(now - self._last_end)
        self._last_end = now


def seconds_per_frame(strategy: str, size: tuple[int, int], frames: int, cache: Path) -> float:
    """The median step interval of `strategy` on the first `frames` frames of replicate 0's k1."""
    overrides = [
        "experiment=protocol_long",
        f"strategy={strategy}",
        f"stream.height={size[0]}",
        f"stream.width={size[1]}",
        f"stream.cache_dir={cache}",
        "stream.pretraining_scenes=[]",
        "logger=none",
        "trainer.enable_progress_bar=false",
    ]
    with tempfile.TemporaryDirectory(prefix="cslam-long-scene-") as out:
        with job_config(overrides, Path(out)) as (cfg, _):
            scene_cfg = dict(replicates(cfg)[0].scene_cfgs["k1"])
            scene_cfg["num_frames"] = frames
            scene = instantiate(scene_cfg)
            for index in range(len(scene)):  # render (and cache) before the clock starts
                scene[index]
            deployment = deployment_from_config(cfg, Path(out))
        timer = UsedFrameIntervals()
        deployment.trainer = timing_trainer(timer)
        adapt_scene(deployment, scene)
    return statistics.median(timer.seconds[3:])  # warm-up: before the first full triplet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--table", type=Path, help="also write DIR/table.json for the docs")
    args = parser.parse_args()
    started = time.perf_counter()
    measured: dict[tuple[int, int], dict[str, float]] = {size: {} for size in SIZES}
    with tempfile.TemporaryDirectory(prefix="cslam-long-frames-") as cache:
        for strategy in STRATEGIES:
            for size in SIZES:
                seconds = seconds_per_frame(strategy, size, args.frames, Path(cache))
                measured[size][strategy] = seconds
                print(f"{strategy} {size[0]}x{size[1]}: {seconds:.3f} s/frame", file=sys.stderr)
    rows = []
    for size in SIZES:
        per_frame = measured[size]
        scene_hours = {s: 500 * per_frame[s] / 3600 for s in STRATEGIES}
        protocol_hours = 3 * SCENES_PER_STRATEGY * sum(scene_hours.values()) / CORES
        rows.append(
            [f"{size[0]}x{size[1]}"]
            + [per_frame[s] for s in STRATEGIES]
            + [60 * scene_hours["dual"], protocol_hours]
        )
        print(f"{size[0]}x{size[1]}: the protocol's runs {protocol_hours:.1f} h on {CORES} cores")
    table = {
        "title": "experiment=protocol_long: seconds per frame by image size, and the projection",
        "columns": [
            "Size",
            *[f"{s} s/frame" for s in STRATEGIES],
            "dual: one 500-frame scene (min)",
            "3 replicates, 2 cores (h)",
        ],
        "rows": rows,
        "formats": {str(i): ".3f" for i in range(1, 5)} | {"5": ".1f", "6": ".1f"},
        "notes": [
            f"One sitting, the first {args.frames} frames of replicate 0's k1 scene (median "
            "step interval of the used frames after three warm-up frames), from random weights. "
            "The projection: 8 scenes of 500 frames per strategy and replicate, 3 replicates, "
            "the four strategies spread over two cores by the fan-out; the pre-training comes "
            "on top."
        ],
    }
    if args.table is not None:
        write_table_result(args.table, table, script_command(__file__), started)


if __name__ == "__main__":
    main()
