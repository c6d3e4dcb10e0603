"""`cslam eval`: KITTI t_err / r_err, ATE and RPE of a predicted trajectory file."""

from __future__ import annotations

import argparse
import functools
import json
import sys

from continual_slam.evaluation.alignment import ALIGNMENTS
from continual_slam.evaluation.kitti_metric import kitti_errors
from continual_slam.evaluation.trajectory_io import read_kitti_pose_pair, read_times


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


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
        type=_positive_float,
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
    gt, pred = read_kitti_pose_pair(args.gt, args.pred)
    times_s = None if args.times is None else read_times(args.times, count=len(gt))
    errors = kitti_errors(gt, pred, times_s, align=args.align)
    result = {**errors.to_dict(), "align": args.align}
    if errors.t_err_percent is None:
        return result, "no segment: the ground-truth path is shorter than 100 m"
    lines = [
        f"t_err {errors.t_err_percent:.4f} %   r_err {errors.r_err_deg_per_100m:.4f} deg/100 m"
        f"   ({errors.segments} segments, alignment {args.align})"
    ]
    for title, unit, bins in (
        ("per length", "m", errors.per_length),
        ("per speed", "m/s", errors.per_speed),
    ):
        if bins:
            lines.append(f"{title}:")
        lines += [
            f"  {key:5g} {unit:<3}  t_err {b.t_err_percent:8.4f} %   "
            f"r_err {b.r_err_deg_per_100m:8.4f} deg/100 m   ({b.segments} segments)"
            for key, b in bins.items()
        ]
    return result, "\n".join(lines)


def _format_statistics(title: str, unit: str, statistics: dict, align: str) -> str:
    values = "   ".join(
        f"{name} {value:.6f}" for name, value in statistics.items() if name != "count"
    )
    return f"{title} ({unit}, {statistics['count']} values, alignment {align}): {values}"


def _ate(args: argparse.Namespace) -> tuple[dict, str]:
    from continual_slam.evaluation.trajectory_metrics import ape_statistics  # evo: only here

    gt, pred = read_kitti_pose_pair(args.gt, args.pred)
    statistics = ape_statistics(gt, pred, align=args.align)
    result = {**statistics, "unit": "m", "align": args.align}
    return result, _format_statistics("ATE", "m", statistics, args.align)


def _rpe(args: argparse.Namespace) -> tuple[dict, str]:
    from continual_slam.evaluation.trajectory_metrics import rpe_statistics  # evo: only here

    gt, pred = read_kitti_pose_pair(args.gt, args.pred)
    statistics = rpe_statistics(
        gt, pred, args.delta, args.delta_unit, args.relation, align=args.align
    )
    unit = "m" if args.relation == "translation" else "deg"
    result = {
        **statistics,
        "unit": unit,
        "relation": args.relation,
        "delta": args.delta,
        "delta_unit": args.delta_unit,
        "align": args.align,
    }
    title = f"RPE {args.relation}, delta {args.delta:g} {args.delta_unit}"
    return result, _format_statistics(title, unit, statistics, args.align)
