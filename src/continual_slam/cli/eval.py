"""`cslam eval`: KITTI t_err / r_err, ATE and RPE of a predicted trajectory file."""

from __future__ import annotations

import argparse
import functools
import json
import sys

from continual_slam.cli.arguments import positive_float
from continual_slam.evaluation.alignment import ALIGNMENTS
from continual_slam.evaluation.trajectory_reports import ate_report, kitti_report, rpe_report


def add_eval_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add the `eval` subcommand (kitti, ate, rpe) to the `cslam` parser."""
    files = argparse.ArgumentParser(add_help=False)
    files.add_argument("--gt", required=True, metavar="GT.txt", help="ground-truth poses (KITTI)")
    files.add_argument("--pred", required=True, metavar="PRED.txt", help="predicted poses (KITTI)")
    files.add_argument(
        "--align",
        choices=ALIGNMENTS,
        default="none",
        help="align the prediction first: scale (least squares), se3 (6-DoF Umeyama) or sim3 "
        "(7-DoF Umeyama); default none, as the method is metric",
    )
    files.add_argument("--json", action="store_true", help="print one JSON object")
    parser = subparsers.add_parser(
        "eval",
        help="trajectory errors: KITTI t_err / r_err, ATE, RPE",
        description="Measure a predicted trajectory against ground truth, both KITTI pose files "
        "(12 numbers, a 3x4 row-major T_world_cam, per line) with one pose per frame.",
    )
    metrics = parser.add_subparsers(dest="metric", metavar="METRIC", required=True)
    kitti = metrics.add_parser(
        "kitti",
        parents=[files],
        help="the KITTI odometry devkit's t_err (%%) and r_err (deg/100 m)",
        description="Segments of 100..800 m every 10 frames, as the official devkit.",
    )
    kitti.add_argument(
        "--times",
        metavar="TIMES.txt",
        help="timestamps (s), one per pose, for the segment speeds (default: 10 Hz)",
    )
    kitti.set_defaults(handler=functools.partial(_guarded, "kitti", _kitti))
    ate = metrics.add_parser(
        "ate", parents=[files], help="absolute trajectory error (m), evo's APE of the positions"
    )
    ate.set_defaults(handler=functools.partial(_guarded, "ate", _ate))
    rpe = metrics.add_parser(
        "rpe", parents=[files], help="relative pose error, evo's RPE of consecutive pairs"
    )
    rpe.add_argument(
        "--delta",
        type=positive_float,
        default=1.0,
        help="pair spacing in --delta-unit (default: 1)",
    )
    rpe.add_argument("--delta-unit", choices=("frames", "meters"), default="frames")
    rpe.add_argument(
        "--relation",
        choices=("translation", "rotation"),
        default="translation",
        help="translation error (m) or rotation angle (deg)",
    )
    rpe.set_defaults(handler=functools.partial(_guarded, "rpe", _rpe))


def _guarded(name: str, evaluate, args: argparse.Namespace) -> int:
    """Run one metric; a bad input file is reported on stderr with exit status 2."""
    try:
        result, text = evaluate(args)
    except (ValueError, OSError) as error:
        print(f"cslam eval {name}: error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2) if args.json else text)
    return 0


def _kitti(args: argparse.Namespace) -> tuple[dict, str]:
    return kitti_report(args.gt, args.pred, args.times, args.align)


def _ate(args: argparse.Namespace) -> tuple[dict, str]:
    return ate_report(args.gt, args.pred, args.align)


def _rpe(args: argparse.Namespace) -> tuple[dict, str]:
    return rpe_report(args.gt, args.pred, args.delta, args.delta_unit, args.relation, args.align)
