"""Time the real online step (the path `python train.py` runs) on synthetic toy frames.

    python scripts/benchmark.py --strategy dual --height 192 --width 640 --cycles 5 --replay 1 \
        --frames 7 --warmup 2 --json [--compare-naive] [--ladder] [--device cuda] \
        [--asynchronous --max-lag-frames 10 [--no-realtime]]

Prints seconds_per_frame (median over the timed frames after the warm-up), min, max and
peak_rss_mb; --compare-naive adds the naive step (everything recomputed in every cycle) run
first in the same process, speedup_vs_naive, max_abs_pose_diff and max_abs_loss_diff; --ladder
adds the fast-path candidates switched on one after the other; --asynchronous runs the fast path
in the asynchronous mode (poses at once, updates behind; the toy camera runs at 10 Hz) and adds
its pose latency, lag and adapted frames. The logic lives in
`scripts/benchmarking.py`.
"""

from __future__ import annotations

import argparse
import json
import logging
import warnings
from pathlib import Path

import torch
from benchmarking import benchmark, compose_benchmark_config, parse_fast_path

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.adaptation.options import AsynchronousOptions
from continual_slam.deploy.config_schema import adaptation_options

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="dual", help="any registered strategy")
    parser.add_argument("--height", type=int, default=192)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--cycles", type=int, default=5, help="update cycles per frame (c)")
    parser.add_argument("--replay", type=int, default=1, help="other environments in the buffer")
    parser.add_argument("--frames", type=int, default=7, help="timed adapted frames")
    parser.add_argument("--warmup", type=int, default=2, help="adapted frames not timed")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    parser.add_argument(
        "--fast-path",
        default="default",
        help="default (the config's: adaptation.split_replay, adaptation.channels_last), none "
        "(the naive step) or a comma list of FastPathOptions fields to use",
    )
    parser.add_argument("--compare-naive", action="store_true")
    parser.add_argument("--ladder", action="store_true", help="time each candidate in turn")
    parser.add_argument("--repeats", type=int, default=1, help="interleaved runs of each path")
    parser.add_argument("--asynchronous", action="store_true", help="updates behind the poses")
    parser.add_argument("--max-lag-frames", type=int, default=10, help="asynchronous lag bound")
    parser.add_argument(
        "--no-realtime", action="store_true", help="asynchronous: frames as fast as read"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides of conf/train.yaml")
    args = parser.parse_args()
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore")

    cfg = compose_benchmark_config(
        CONF_DIR, args.strategy, args.height, args.width, args.cycles, args.device, args.overrides
    )
    report = benchmark(
        cfg,
        frames=args.frames,
        warmup=args.warmup,
        replay=args.replay,
        fast_path=FastPathOptions.from_adaptation(adaptation_options(cfg))
        if args.fast_path == "default"
        else parse_fast_path(args.fast_path),
        compare_naive=args.compare_naive,
        ladder=args.ladder,
        repeats=args.repeats,
        asynchronous=AsynchronousOptions(True, args.max_lag_frames, not args.no_realtime)
        if args.asynchronous
        else None,
    )
    print(json.dumps(report, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
