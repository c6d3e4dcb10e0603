"""The rotation a strategy carries from one scene into the next, per protocol replicate.

    python scripts/rotation_carryover.py PROTOCOL_RUN_DIR --out docs/results/c_r1_k1

Reads the per-frame diagnostics of PROTOCOL_RUN_DIR (a `python train.py experiment=protocol`
folder) for the run `--run` (default r1-k1: the stream c -> r1 -> k1) of each `--strategies`
and writes OUT/table.json (continual_slam.evaluation.carryover): predicted and true rotation
per frame at the end of r1 and the start of k1, k1's median predicted depth early and later,
and k1's ATE. `cslam results render` turns it into the docs' `results:<name>:table` blocks.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from continual_slam.evaluation.carryover import carryover_rows, carryover_table
from continual_slam.evaluation.table_result import script_command, write_table_result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("protocol_dir", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="results folder for table.json")
    parser.add_argument("--run", default="r1-k1", help="the run (stream after c) to read")
    parser.add_argument("--strategies", nargs="+", default=["dual", "expert", "general"])
    parser.add_argument("--last-frames", type=int, default=10)
    parser.add_argument("--first-frames", type=int, default=20)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    previous, following = args.run.split("-")
    rows = carryover_rows(
        args.protocol_dir,
        args.strategies,
        args.run,
        last_frames=args.last_frames,
        first_frames=args.first_frames,
    )
    if not rows:
        print(f"error: no finished {args.run} runs under {args.protocol_dir}", file=sys.stderr)
        return 1
    table = carryover_table(rows, previous, following)
    protocol_json = args.protocol_dir / "protocol.json"
    source = json.loads(protocol_json.read_text()).get("git") if protocol_json.exists() else None
    table["notes"] = [
        f"Mean |rotation| per used frame over the last {args.last_frames} frames of "
        f"{previous} and the first {args.first_frames} of {following} (c -> {previous} -> "
        f"{following}); median depth of {following}'s 2nd and 25th used frame. One row per "
        "replicate and strategy."
        + (f" Protocol run at commit `{str(source['commit'])[:12]}`." if source else "")
    ]
    command = script_command(__file__, argv)
    path = write_table_result(args.out, table, command, started)
    print(f"wrote {path} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
