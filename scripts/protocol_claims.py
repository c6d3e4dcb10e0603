"""The paper's claim (the reference strategy ahead of each baseline) over several protocol runs,
side by side, written as a results table.

    python scripts/protocol_claims.py --result "100 frames" RUN_A/protocol.json \
        --result "500 frames" RUN_B/protocol.json --out docs/results/NAME

Per baseline and score: the reference strategy minus the baseline paired per replicate within
each run, its 95 % interval and whether the interval excludes zero. The runs need not share
replicates (they are not paired with each other). Writes OUT/table.json
(continual_slam.evaluation.protocol.compare) with the command and the git commit; `cslam results
render` turns it into the docs' `results:NAME:table` blocks.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from continual_slam.evaluation.protocol.compare import protocol_claims_table
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.table_result import script_command, write_table_result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--result",
        nargs=2,
        action="append",
        required=True,
        metavar=("LABEL", "PROTOCOL_JSON"),
        help="a label and a protocol.json (repeat, in the order of the table's columns)",
    )
    parser.add_argument("--out", type=Path, required=True, help="results folder for table.json")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    try:
        results = [(label, ProtocolResult.read(Path(path))) for label, path in args.result]
        table = protocol_claims_table(results)
    except (ValueError, OSError, KeyError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    table["notes"] += [
        "; ".join(
            f"{label}: {result.command} at {result.git['commit'][:12]}" for label, result in results
        )
        + "."
    ]
    command = script_command(__file__, argv)
    print(f"wrote {write_table_result(args.out, table, command, started)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
