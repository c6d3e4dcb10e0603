"""The cost per adapted frame of each add-on: a strategy with it against the same strategy bare.

    python scripts/benchmark_addons.py --height 96 --width 320 --cycles 5 --frames 6 \
        --warmup 2 --repeats 2 [--table DIR]

Per combination (`general` bare and with each registered add-on on its network, and `dual`
bare and with EWC on its generalizer) a short first scene (4 frames, so that the penalties of
EWC, SI and MAS are active) and then the timed scene of toy frames run under the batch job's
Trainer from the same seeded weights, with one replayed environment in the buffer. A frame's
time is the interval between the ends of consecutive adapted training steps. The combinations
alternate (repeat 1 of every one, then repeat 2, ...), so a change of the machine's load hits
all alike. Prints the median seconds per frame and the ratio to the bare strategy;
`--table DIR` writes DIR/table.json for the docs (`cslam results render`).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import inspect
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import lightning as L
import torch
from benchmarking import AdaptedFrameIntervals, timing_trainer

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.buffers import ReplaySample, UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets
from continual_slam.deploy.stream import Deployment, adapt_scene
from continual_slam.evaluation.table_result import script_command, write_table_result
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import ADDONS, STRATEGIES
from continual_slam.slam import OdometryBackend


def combinations() -> list[tuple[str, str, str | None]]:
    """(strategy, learner, add-on or None) of every timed combination."""
    general = [("general", "network", None)] + [("general", "network", n) for n in ADDONS.names()]
    return general + [("dual", "generalizer", None), ("dual", "generalizer", "ewc")]


def label(strategy: str, learner: str, addon: str | None) -> str:
    return strategy if addon is None else f"{strategy} + {addon} ({learner})"


def time_combination(args, scenes: list[ToyScene], replayed, combination) -> list[float]:
    strategy_name, learner, addon = combination
    L.seed_everything(0, workers=True, verbose=False)
    cls = STRATEGIES.get(strategy_name)
    buffer = UnboundedBuffer(seed=0)
    for triplet in replayed:
        buffer.add(ReplaySample.from_triplet(triplet, "earlier"))
    loss = SelfSupervisedLoss(automask=False)
    addons = None
    if addon is not None:
        addon_cls = ADDONS.get(addon)
        # what a run gives it: the online loss (the config adapter), its own buffer (its YAML)
        parameters = inspect.signature(addon_cls).parameters
        arguments = {"loss": loss} if "loss" in parameters else {}
        if "buffer" in parameters:
            arguments["buffer"] = UnboundedBuffer(seed=1)
        addons = {learner: {addon: addon_cls(**arguments)}}
    strategy = cls(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4, foreach=True),
        buffer=buffer if cls.uses_replay else None,
        addons=addons,
    )
    deployment = Deployment(
        strategy,
        loss,
        OdometryBackend(),
        AdaptationOptions(update_cycles=args.cycles, min_distance_m=0.0),
        trainer=timing_trainer(AdaptedFrameIntervals()),  # the first scene: not timed
    )
    adapt_scene(deployment, scenes[0], 0)
    timer = AdaptedFrameIntervals()
    adapt_scene(replace(deployment, trainer=timing_trainer(timer)), scenes[1], 1)
    return timer.seconds[args.warmup :]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--cycles", type=int, default=5)
    parser.add_argument("--frames", type=int, default=6, help="timed adapted frames per run")
    parser.add_argument("--warmup", type=int, default=2, help="adapted frames not timed")
    parser.add_argument("--repeats", type=int, default=2, help="alternating runs of each")
    parser.add_argument("--table", type=Path, help="also write DIR/table.json for the docs")
    args = parser.parse_args()
    started = time.perf_counter()
    frames = 2 + args.warmup + args.frames  # frames 1 and 2 have no triplet
    size = {"height": args.height, "width": args.width}
    scenes = [ToyScene(num_frames=4, seed=2, **size), ToyScene(num_frames=frames, seed=0, **size)]
    earlier = ToyScene(num_frames=4, seed=1, environment="earlier", **size)
    replayed = [SceneTriplets([earlier])[i] for i in range(2)]
    seconds: dict[tuple, list[float]] = {c: [] for c in combinations()}
    with contextlib.redirect_stdout(sys.stderr):
        for _ in range(args.repeats):
            for combination in seconds:
                seconds[combination] += time_combination(args, scenes, replayed, combination)
    medians = {c: statistics.median(s) for c, s in seconds.items()}
    rows = []
    for combination, median in medians.items():
        bare = medians[(combination[0], combination[1], None)]
        rows.append([label(*combination), median, median / bare, len(seconds[combination])])
        print(f"{rows[-1][0]:<34} {median:.3f} s/frame  x{median / bare:.3f}")
    load = os.getloadavg()[0]
    print(f"load average {load:.2f}, {torch.get_num_threads()} threads")
    if args.table is not None:
        table = {
            "title": "Cost of the add-ons: seconds per adapted frame",
            "columns": ["Strategy", "s/frame (median)", "Ratio to the bare strategy", "Frames"],
            "rows": rows,
            "formats": {"1": ".3f", "2": ".3f", "3": "d"},
            "notes": [
                f"One sitting, the combinations alternating in one process: "
                f"{args.height}x{args.width}, c = {args.cycles}, one replayed environment, "
                f"the second scene of a run, {torch.get_num_threads()} threads, load average "
                f"{load:.2f} at the end."
            ],
        }
        command = script_command(__file__)
        write_table_result(args.table, table, command, started)


if __name__ == "__main__":
    main()
