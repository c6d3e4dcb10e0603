"""`cslam results add RUN_DIR NAME` and `cslam results render [--check] [--figures]`: a run's
result files committed under docs/results/NAME/, and the README's and docs' results tables (and
figures) regenerated from them."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from continual_slam.cli.errors import report_error


def add_results_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add the `results` subcommand to the `cslam` parser."""
    parser = subparsers.add_parser(
        "results",
        help="results tables in the docs, generated from committed result files",
        description="Markdown blocks between <!-- results:<name>:<table> begin --> and "
        "<!-- results:<name>:<table> end --> are made from <results-dir>/<name>/protocol.json "
        "(tables: errors, aq, rq, differences, update_cycles), <results-dir>/<name>/"
        "summary.json (table: scenes) or <results-dir>/<name>/table.json (table: table), which "
        "analysis scripts such as scripts/compare_runs.py and scripts/rotation_carryover.py "
        "write there themselves (their --out or --table folder); the block "
        "results:config:groups is the table of conf/'s config groups.",
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    add = actions.add_parser(
        "add",
        help="copy a run's result files into <results-dir>/NAME/ and draw its figures",
        description="From a protocol run folder: protocol.json. From a `python train.py` run "
        "folder: summary.json and each scene's trajectory.txt and ground_truth.txt (what "
        "summary.png is drawn from) and, from a slam=gtsam run, trajectory_odometry.txt and "
        "map.png. A table.json is not added: the analysis script that makes it (e.g. "
        "scripts/compare_runs.py, scripts/rotation_carryover.py) writes it into "
        "<results-dir>/NAME/ itself.",
    )
    add.add_argument("run_dir", type=Path, help="the run folder (Hydra's run dir)")
    add.add_argument("name", help="the results' name: docs/results/NAME/, results:NAME:<table>")
    add.add_argument("--root", type=Path, default=Path("."), help="repository root")
    add.add_argument("--results-dir", type=Path, default=None, help="default: <root>/docs/results")
    add.set_defaults(handler=_add)
    render = actions.add_parser(
        "render",
        help="rewrite the generated blocks (or --check them)",
        description="Rewrite each results block from <results-dir>/<name>/protocol.json, "
        "summary.json or table.json (or, with --check, report the blocks that differ).",
    )
    render.add_argument(
        "files", nargs="*", type=Path, help="Markdown files (default: README.md and docs/*.md)"
    )
    render.add_argument("--root", type=Path, default=Path("."), help="repository root")
    render.add_argument(
        "--results-dir",
        type=Path,
        default=None,
        help="folder of <name>/protocol.json, summary.json or table.json "
        "(default: <root>/docs/results)",
    )
    render.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 listing every block that differs from its result file",
    )
    render.add_argument(
        "--figures",
        action="store_true",
        help="also re-draw the figures: figures/*.png from a protocol.json, summary.png from a "
        "summary.json (a table.json has none)",
    )
    render.set_defaults(handler=_render)


def _add(args: argparse.Namespace) -> int:
    from continual_slam.evaluation.protocol.render import publish_result
    from continual_slam.run_state import saved_progress

    results_dir = args.results_dir or args.root / "docs" / "results"
    try:
        progress = saved_progress(args.run_dir / "state")
        finished = None if progress is None else list(progress.completed_scenes)
        target, copied, drawn = publish_result(args.run_dir, results_dir, args.name, finished)
    except (FileNotFoundError, ValueError) as error:
        return report_error(error, status=1)
    print(f"copied {len(copied)} file(s) into {target}")
    for path in drawn:
        print(f"drew {path}")
    return 0


def _render(args: argparse.Namespace) -> int:
    from continual_slam.evaluation.protocol.render import render_repository

    files, problems, drawn = render_repository(
        args.root, args.results_dir, args.files, check=args.check, figures=args.figures
    )
    for path in drawn:
        print(f"drew {path}")
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        what = "differ" if args.check else "could not be rendered"
        print(
            f"{len(problems)} results block(s) {what}; run `cslam results render`", file=sys.stderr
        )
        return 1
    print(f"{len(files)} file(s) {'checked' if args.check else 'rendered'}")
    return 0
