"""What loop closure buys over replicates of experiment=loop, written as a results table.

    python scripts/loop_closure_table.py RUN_0 RUN_1 RUN_2 --out docs/results/loop_replicates

Each RUN is a finished `python train.py experiment=loop` run folder (one scene, slam=gtsam).
Writes OUT/table.json (continual_slam.evaluation.loop_closure_report) with the command and the
git commit; `cslam results render` turns it into the docs' `results:NAME:table` blocks.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from continual_slam.evaluation.loop_closure_report import loop_closure_table
from continual_slam.evaluation.table_result import script_command, write_table_result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders, one per replicate")
    parser.add_argument("--out", type=Path, required=True, help="results folder for table.json")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    try:
        table = loop_closure_table(args.runs)
    except (ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    command = script_command(__file__, argv)
    print(f"wrote {write_table_result(args.out, table, command, started)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
