"""Our online step beside the authors' own (../shared/tools/authors_step.py), in one sitting:

    python scripts/compare_with_authors.py --sizes 96x320 192x640 --rounds 2 --threads 2 \
        --table docs/results/authors_side_by_side

Per size, `rounds` times in turn: the authors' step (CL-SLAM 4ac27f6, dual, random inputs in
their format), our exact step (`scripts/benchmark.py`, the fast path, bit-identical to the naive
step), our fast preset (`adaptation=fast`) and the preset without adaptive update cycles (whose
saving depends on the frames); each a fresh process with the same thread count,
c, replayed environments, timed and warm-up frames. A program's figure is the median of its
rounds' medians; the ratio is the authors' figure over ours. The 1-minute load average is taken
before and after each size. Run it on an otherwise idle machine: with other work on the cores
torch's threads stall at every barrier.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AUTHORS_TOOL = ROOT.parent / "shared" / "tools" / "authors_step.py"
#: our steps: the benchmark's extra arguments (the preset without its data-dependent part too)
OURS = {
    "exact": [],
    "fast preset": ["adaptation=fast"],
    "fast preset, fixed c": ["adaptation=fast", "adaptation.adaptive_cycles.enabled=false"],
}


def _json_line(command: list[str]) -> dict:
    """Run a program that prints one JSON object last on stdout; its stderr is shown on failure."""
    result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    if result.returncode != 0:
        sys.exit(f"{shlex.join(command)} failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def _commands(args, height: int, width: int) -> dict[str, list[str]]:
    common = ["--cycles", str(args.cycles), "--replay", str(args.replay)]
    common += ["--frames", str(args.frames), "--warmup", str(args.warmup)]
    common += ["--threads", str(args.threads), "--height", str(height), "--width", str(width)]
    commands = {"authors": [sys.executable, str(args.authors_tool), *common, "--json"]}
    for name, extra in OURS.items():
        bench = [sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--strategy", "dual"]
        commands[name] = [*bench, *common, "--json", *extra]
    return commands


def measure(args) -> list[dict]:
    """Per size and program: every round's median seconds per frame, and the load averages."""
    rows = []
    for size in args.sizes:
        height, width = (int(v) for v in size.split("x"))
        commands = _commands(args, height, width)
        seconds: dict[str, list[float]] = {name: [] for name in commands}
        steps: dict[str, list[float]] = {name: [] for name in commands}
        load_before = os.getloadavg()[0]
        for _ in range(args.rounds):
            for name, command in commands.items():
                report = _json_line(command)
                seconds[name].append(float(report["seconds_per_frame"]))
                # the authors' step always takes c steps per network and frame
                steps[name].append(float(report.get("update_steps_mean", args.cycles)))
                print(f"{size} {name}: {seconds[name][-1]:.3f} s/frame", file=sys.stderr)
        rows.append(
            {
                "size": size,
                "seconds": seconds,
                "steps": steps,
                "load_average": [load_before, os.getloadavg()[0]],
            }
        )
    return rows


def table(args, rows: list[dict]) -> dict:
    """The table.json content (title, columns, rows, formats, notes) of the measured rows."""
    body = []
    for row in rows:
        authors = statistics.median(row["seconds"]["authors"])
        for name, values in row["seconds"].items():
            median = statistics.median(values)
            rounds = ", ".join(f"{v:.2f}" for v in values)
            steps = statistics.mean(row["steps"][name])
            body.append([row["size"], name, median, rounds, steps, authors / median])
    loads = "; ".join(
        f"{row['size']}: {row['load_average'][0]:.2f} before, {row['load_average'][1]:.2f} after"
        for row in rows
    )
    return {
        "title": "Our online step beside the authors' (seconds per frame)",
        "columns": [
            "Size",
            "Step",
            "s/frame",
            "s/frame per round",
            "Steps per learner and frame",
            "Authors' s/frame over this",
        ],
        "rows": body,
        "formats": {"2": ".2f", "4": ".2f", "5": ".2f"},
        "notes": [
            f"Dual, c = {args.cycles}, {args.replay} replayed environment(s), {args.threads} "
            f"threads, {args.frames} timed frames after {args.warmup} warm-up frame(s) per run; "
            f"the programs alternate, {args.rounds} rounds; a program's s/frame is the median of "
            "its rounds' medians. authors: ../shared/tools/authors_step.py (CL-SLAM 4ac27f6); "
            "exact: scripts/benchmark.py (the default fast path, bit-identical to the naive "
            "step); fast preset: the same with adaptation=fast; fixed c: without its adaptive "
            "update cycles. Steps: optimiser steps per learner and timed frame (mean over the "
            "rounds); the adaptive cycles' count depends on the frames, here the benchmark's "
            "toy frames from random weights.",
            f"1-minute load average: {loads}.",
        ],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=["96x320", "192x640"], help="HxW")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--cycles", type=int, default=5)
    parser.add_argument("--replay", type=int, default=1)
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--authors-tool", type=Path, default=AUTHORS_TOOL)
    parser.add_argument("--table", type=Path, help="write DIR/table.json for the docs")
    args = parser.parse_args()
    if not args.authors_tool.is_file():
        parser.error(f"--authors-tool {args.authors_tool} not found")
    started = time.perf_counter()
    result = table(args, measure(args))
    print(json.dumps(result, indent=2))
    if args.table is not None:
        from continual_slam.evaluation.table_result import script_command, write_table_result

        command = script_command(__file__)
        write_table_result(args.table, result, command, started)


if __name__ == "__main__":
    main()
