"""One strategy of two protocol runs compared replicate by replicate, written as a results table.

    python scripts/compare_protocols.py RUN_A/protocol.json dual "exact" \
        RUN_B/protocol.json dual "adaptation=fast" --out docs/results/NAME

Both runs must have run the same replicates (seeds and scene instances). Writes OUT/table.json
(continual_slam.evaluation.protocol.compare) with the command and the git commit; `cslam
results render` turns it into the docs' `results:NAME:table` blocks.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from continual_slam.evaluation.protocol.compare import protocol_comparison_table
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.table_result import script_command, write_table_result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for which in ("first", "second"):
        parser.add_argument(f"{which}_protocol", type=Path, help=f"the {which} protocol.json")
        parser.add_argument(f"{which}_strategy")
        parser.add_argument(f"{which}_label")
    parser.add_argument("--note", action="append", default=[], help="a line under the table")
    parser.add_argument("--out", type=Path, required=True, help="results folder for table.json")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    try:
        first, second = (
            ProtocolResult.read(path) for path in (args.first_protocol, args.second_protocol)
        )
        table = protocol_comparison_table(
            first,
            second,
            args.first_strategy,
            args.second_strategy,
            (args.first_label, args.second_label),
        )
    except (ValueError, OSError, KeyError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    table["notes"] += [
        f"{args.first_label}: {first.command} at {first.git['commit'][:12]}; "
        f"{args.second_label}: {second.command} at {second.git['commit'][:12]}.",
        *args.note,
    ]
    command = script_command(__file__, argv)
    print(f"wrote {write_table_result(args.out, table, command, started)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
