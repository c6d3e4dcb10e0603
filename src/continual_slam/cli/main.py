"""The `cslam` console script."""

from __future__ import annotations

import argparse
import sys

from continual_slam.cli import listing
from continual_slam.cli.errors import full_errors_wanted, report_error
from continual_slam.cli.eval import add_eval_parser
from continual_slam.cli.live import add_live_parser
from continual_slam.cli.results import add_results_parser
from continual_slam.cli.synth import add_synth_parser
from continual_slam.cli.view import add_view_parser
from continual_slam.errors import UserError
from continual_slam.registry import REGISTRIES

LISTABLE = sorted([*REGISTRIES, "environments"])


def _list(args: argparse.Namespace) -> int:
    kinds = [args.kind] if args.kind else LISTABLE
    for kind in kinds:
        print(f"{kind}:")
        if kind == "environments":
            from continual_slam.synthetic.environments import list_environments

            entries = list_environments()
        else:
            entries = listing.entries(kind)
        for name, summary in entries:
            print(f"  {name:<16} {summary}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cslam",
        description="Continual SLAM toolkit. Training runs through `python train.py` (Hydra); "
        "this command lists components and runs the utilities.",
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="show the traceback of a refused command (a setting or file given wrongly)",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    listing = commands.add_parser("list", help="list registered components")
    listing.add_argument("kind", nargs="?", choices=LISTABLE, help="one kind only")
    listing.set_defaults(handler=_list)
    add_synth_parser(commands)
    add_eval_parser(commands)
    add_results_parser(commands)
    add_live_parser(commands)
    add_view_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one `cslam` command; a user's mistake ends it with `error: ...` and status 2
    (`continual_slam.cli.errors`), its traceback with --verbose."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except UserError as error:
        if args.verbose or full_errors_wanted():
            raise
        return report_error(error)


if __name__ == "__main__":
    sys.exit(main())
