"""The `cslam` console script."""

from __future__ import annotations

import argparse
import sys

from continual_slam.registry import REGISTRIES


def _list(args: argparse.Namespace) -> int:
    kinds = [args.kind] if args.kind else sorted(REGISTRIES)
    for kind in kinds:
        registry = REGISTRIES[kind]
        print(f"{kind}:")
        for name, cls in registry.items():
            summary = (cls.__doc__ or "").strip().splitlines()
            print(f"  {name:<16} {summary[0] if summary else ''}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cslam",
        description="Continual SLAM toolkit. Training runs through `python train.py` (Hydra); "
        "this command lists components and runs the utilities.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    listing = commands.add_parser("list", help="list registered components")
    listing.add_argument("kind", nargs="?", choices=sorted(REGISTRIES), help="one kind only")
    listing.set_defaults(handler=_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
