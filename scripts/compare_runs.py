"""Two variants of `python train.py` compared over paired replicates, written as a results table.

    python scripts/compare_runs.py --variant "auto-mask on" RUN_A0 RUN_A1 RUN_A2 \
        --variant "auto-mask off" RUN_B0 RUN_B1 RUN_B2 --out docs/results/NAME

Replicate r of one variant pairs with replicate r of the other (same seed, say). Writes
OUT/table.json (continual_slam.evaluation.run_comparison) with the command and the git commit;
`cslam results render` turns it into the docs' `results:NAME:table` blocks.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from continual_slam.evaluation.run_comparison import comparison_table
from continual_slam.evaluation.table_result import script_command, write_table_result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--variant", nargs="+", action="append", required=True, metavar=("LABEL", "RUN"),
        help="a label and its run folders, one per replicate (twice)",
    )  # fmt: skip
    parser.add_argument("--metric", default="ate_percent_of_path")
    parser.add_argument("--metric-label", default="ATE (% of path)")
    parser.add_argument("--note", action="append", default=[], help="a line under the table")
    parser.add_argument("--out", type=Path, required=True, help="results folder for table.json")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    variants = {label: [Path(run) for run in runs] for label, *runs in args.variant}
    try:
        table = comparison_table(variants, args.metric, args.metric_label)
    except (ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    table["notes"] += args.note
    command = script_command(__file__, argv)
    print(f"wrote {write_table_result(args.out, table, command, started)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
