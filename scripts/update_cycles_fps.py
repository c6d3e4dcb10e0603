"""Table 5's "Relative FPS" column: frames per second of the online step for c = 1..6 cycles.

    python scripts/update_cycles_fps.py --strategy dual --height 192 --width 640 --replay 1 \
        --frames 5 --warmup 1 [--cycles 1 2 3 4 5 6] [--json]

Times the real online step (`scripts/benchmarking.py`, the path train.py runs, fast path on)
for every cycle count in this one process, and prints a Markdown table of seconds per frame,
frames per second and the frames per second relative to the first count, beside the paper's
(Table 5: 1.00, 0.56, 0.40, 0.30, 0.24, 0.20 for c = 1..6). The errors of Table 5 come from the
protocol (`python train.py experiment=protocol`), which also reports this column, measured at
its own image size.
"""

from __future__ import annotations

import argparse
import json
import logging
import warnings
from pathlib import Path

from benchmarking import benchmark, compose_benchmark_config

from continual_slam.adaptation.fast_path import FastPathOptions

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
PAPER_RELATIVE_FPS = {1: 1.00, 2: 0.56, 3: 0.40, 4: 0.30, 5: 0.24, 6: 0.20}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="dual")
    parser.add_argument("--height", type=int, default=192)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--replay", type=int, default=1, help="other environments in the buffer")
    parser.add_argument("--frames", type=int, default=5, help="timed adapted frames per count")
    parser.add_argument("--warmup", type=int, default=1, help="adapted frames not timed")
    parser.add_argument("--cycles", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore")

    rows = []
    for cycles in args.cycles:
        cfg = compose_benchmark_config(CONF_DIR, args.strategy, args.height, args.width, cycles)
        report = benchmark(cfg, args.frames, args.warmup, args.replay, FastPathOptions())
        rows.append({"cycles": cycles, "seconds_per_frame": report["seconds_per_frame"]})
    for row in rows:
        row["frames_per_second"] = 1.0 / row["seconds_per_frame"]
        row["relative_fps"] = row["frames_per_second"] / rows[0]["frames_per_second"]
        row["paper_relative_fps"] = PAPER_RELATIVE_FPS.get(row["cycles"])
    if args.json:
        size = [args.height, args.width]
        print(json.dumps({"strategy": args.strategy, "size": size, "rows": rows}))
        return
    print("| Updates | s / frame | FPS | Relative FPS | Paper |")
    print("|---|---|---|---|---|")
    for row in rows:
        paper = "" if row["paper_relative_fps"] is None else f"{row['paper_relative_fps']:.2f}"
        print(
            f"| {row['cycles']} | {row['seconds_per_frame']:.2f} | {row['frames_per_second']:.3f} "
            f"| {row['relative_fps']:.2f} | {paper} |"
        )


if __name__ == "__main__":
    main()
