"""Trajectory errors of two KITTI pose files, as a JSON-ready dict and a few lines of text
(what `cslam eval kitti | ate | rpe` prints). Bad files raise ValueError or OSError naming the
file."""

from __future__ import annotations

from pathlib import Path

from continual_slam.evaluation.kitti_metric import kitti_errors
from continual_slam.evaluation.trajectory_io import read_kitti_pose_pair, read_times


def kitti_report(
    gt_path: Path | str, pred_path: Path | str, times_path: Path | str | None, align: str
) -> tuple[dict, str]:
    """The devkit's t_err (%) and r_err (deg/100 m), overall, per length and per speed."""
    gt, pred = read_kitti_pose_pair(gt_path, pred_path)
    times_s = None if times_path is None else read_times(times_path, count=len(gt))
    errors = kitti_errors(gt, pred, times_s, align=align)
    result = {**errors.to_dict(), "align": align}
    if errors.t_err_percent is None:
        return result, "no segment: the ground-truth path is shorter than 100 m"
    lines = [
        f"t_err {errors.t_err_percent:.4f} %   r_err {errors.r_err_deg_per_100m:.4f} deg/100 m"
        f"   ({errors.segments} segments, alignment {align})"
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


def ate_report(gt_path: Path | str, pred_path: Path | str, align: str) -> tuple[dict, str]:
    """Absolute trajectory error (m): evo's APE of the positions."""
    from continual_slam.evaluation.trajectory_metrics import ape_statistics  # evo: only here

    gt, pred = read_kitti_pose_pair(gt_path, pred_path)
    statistics = ape_statistics(gt, pred, align=align)
    result = {**statistics, "unit": "m", "align": align}
    return result, _format_statistics("ATE", "m", statistics, align)


def rpe_report(
    gt_path: Path | str,
    pred_path: Path | str,
    delta: float,
    delta_unit: str,
    relation: str,
    align: str,
) -> tuple[dict, str]:
    """Relative pose error of pairs `delta` frames or metres apart: translation (m) or rotation
    angle (deg), evo's RPE."""
    from continual_slam.evaluation.trajectory_metrics import rpe_statistics  # evo: only here

    gt, pred = read_kitti_pose_pair(gt_path, pred_path)
    statistics = rpe_statistics(gt, pred, delta, delta_unit, relation, align=align)
    unit = "m" if relation == "translation" else "deg"
    result = {
        **statistics,
        "unit": unit,
        "relation": relation,
        "delta": delta,
        "delta_unit": delta_unit,
        "align": align,
    }
    title = f"RPE {relation}, delta {delta:g} {delta_unit}"
    return result, _format_statistics(title, unit, statistics, align)


def _format_statistics(title: str, unit: str, statistics: dict, align: str) -> str:
    values = "   ".join(
        f"{name} {value:.6f}" for name, value in statistics.items() if name != "count"
    )
    return f"{title} ({unit}, {statistics['count']} values, alignment {align}): {values}"
