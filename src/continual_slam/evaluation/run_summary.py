"""The end of a deployment run for people: the per-scene table and summary.png.

Both read what the run wrote: summary.json's rows (one per scene, metrics.json's values and the
scene folder's name) and, for the picture, each scene folder's trajectory.txt and
ground_truth.txt, so a resumed run summarises the scenes of its earlier processes too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from continual_slam.evaluation.tables import Table
from continual_slam.evaluation.trajectory_io import read_kitti_poses

TABLE_COLUMNS = (
    # (header, metrics key, format)
    ("path m", "path_length_m", "7.1f"),
    ("turn deg", "heading_change_deg", "8.0f"),
    ("length x", "path_length_ratio", "8.2f"),
    ("ATE m", "ate_m", "7.2f"),
    ("ATE %", "ate_percent_of_path", "6.1f"),
    ("t_err %", "t_err_percent", "7.2f"),
    ("r_err", "r_err_deg_per_100m", "6.2f"),
    ("used", "frames_used", "5d"),
    ("s/frame", "seconds_per_frame", "7.3f"),
)
#: columns shown when some scene has them: depth against ground-truth depth, the map against
#: the world's geometry (slam=gtsam)
OPTIONAL_COLUMNS = (
    ("abs rel", "depth_abs_rel", "7.3f"),
    ("F@0.5m", "map_fscore_50cm", "6.2f"),
)


def _columns(scenes: list[dict]) -> list[tuple[str, str, str]]:
    present = [c for c in OPTIONAL_COLUMNS if any(row.get(c[1]) is not None for row in scenes)]
    return [*TABLE_COLUMNS, *present]


def format_summary_table(scenes: list[dict]) -> str:
    """A plain-text table, one row per scene: ground-truth path length and heading change, the
    estimate's path length over the truth's, ATE (m and % of the path), KITTI t_err / r_err
    ('-' where a scene is shorter than 100 m or has no ground truth), frames used, s/frame, and
    where a scene has them the depth's abs rel and the map's F-score at 0.5 m."""
    width = max([len("scene"), *(len(str(row["scene"])) for row in scenes)])
    columns = _columns(scenes)

    def cell(value, fmt: str) -> str:
        return f"{'-':>{_width(fmt)}}" if value is None else format(value, fmt)

    header = " ".join([f"{'scene':<{width}}"] + [f"{h:>{_width(f)}}" for h, _, f in columns])
    rows = [header, "-" * len(header)]
    for row in scenes:
        cells = [cell(row.get(key), fmt) for _, key, fmt in columns]
        rows.append(" ".join([f"{row['scene']:<{width}}", *cells]))
    return "\n".join(rows)


def run_summary_table(scenes: list[dict]) -> Table:
    """summary.json's rows as a Markdown-ready table (one run: single values)."""
    columns = [
        "Scene",
        "Path (m)",
        "Turn (deg)",
        "Length estimate / truth",
        "ATE (m)",
        "ATE (% of path)",
        "t_err (%)",
        "r_err (deg/100 m)",
        "Frames used",
        "s/frame",
    ]
    keys = [key for _, key, _ in TABLE_COLUMNS]
    formats = {
        1: ".1f",
        2: ".0f",
        3: ".2f",
        4: ".2f",
        5: ".1f",
        6: ".2f",
        7: ".2f",
        8: "d",
        9: ".3f",
    }
    rows = [[row["scene"], *(row.get(key) for key in keys)] for row in scenes]
    extra: list[tuple[str, str, str]] = []
    if any(row.get("depth_abs_rel") is not None for row in scenes):
        extra += [
            ("Depth abs rel", "depth_abs_rel", ".3f"),
            ("Depth abs rel, median-scaled", "depth_median_scaled_abs_rel", ".3f"),
        ]
    if any("loops_accepted" in row for row in scenes):  # slam=gtsam: before and after the loops
        extra += [
            ("ATE odometry only (m)", "ate_m_odometry", ".2f"),
            ("Loops accepted", "loops_accepted", "d"),
            ("Loops rejected", "loops_rejected", "d"),
        ]
    if any(row.get("map_fscore_50cm") is not None for row in scenes):
        extra += [
            ("Map F@0.5 m", "map_fscore_50cm", ".2f"),
            ("Map F@0.5 m, odometry only", "map_odometry_fscore_50cm", ".2f"),
            ("Map accuracy (m)", "map_accuracy_mean_m", ".2f"),
        ]
    for header, key, fmt in extra:
        formats[len(columns)] = fmt
        columns.append(header)
        for cells, row in zip(rows, scenes, strict=True):
            cells.append(row.get(key))
    return Table(
        title="Per-scene errors",
        columns=columns,
        rows=rows,
        formats=formats,
        notes=[
            "One run. t_err and r_err only where a scene drives 100 m or more (KITTI segments); "
            "turn: the range of the ground truth's heading."
        ],
    )


def plot_run_summary(path: Path, scenes_dir: Path, scenes: list[dict]) -> None:
    """summary.png: every scene's top-down trajectory (estimate, the odometry alone where a
    pose graph closed loops, and the ground truth; x right, z forward) in one row of panels;
    below them the ATE per scene as a percentage of its path length beside the estimate's path
    length over the truth's, and, where the scenes have them, the depth's abs rel and the map's
    F-score at 0.5 m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    count = max(len(scenes), 1)
    # constrained layout keeps the axis labels, the twin axis and the legends apart
    figure = plt.figure(figsize=(max(3.2 * count, 8.0), 6.8), layout="constrained")
    grid = figure.add_gridspec(2, count, height_ratios=[3, 2])
    for column, row in enumerate(scenes):
        axes = figure.add_subplot(grid[0, column])
        folder = scenes_dir / row["scene"]
        pred = read_kitti_poses(folder / "trajectory.txt")
        gt_path = folder / "ground_truth.txt"
        if gt_path.exists():
            gt = read_kitti_poses(gt_path)
            axes.plot(gt[:, 0, 3], gt[:, 2, 3], "k--", lw=1, label="ground truth")
        odometry_path = folder / "trajectory_odometry.txt"
        if odometry_path.exists():
            odometry = read_kitti_poses(odometry_path)
            axes.plot(odometry[:, 0, 3], odometry[:, 2, 3], "C1:", lw=1.2, label="odometry only")
        axes.plot(pred[:, 0, 3], pred[:, 2, 3], "C0-", lw=1.5, label="estimate")
        axes.plot(pred[:1, 0, 3], pred[:1, 2, 3], "go", ms=4)
        axes.set_title(row["scene"], fontsize=8)
        axes.set_xlabel("x [m]")
        axes.axis("equal")
        if column == 0:
            axes.set_ylabel("z [m]")
            axes.legend(loc="best", fontsize=7)
    quality = [
        (key, label)
        for key, label in (
            ("depth_abs_rel", "depth abs rel"),
            ("map_fscore_50cm", "map F-score at 0.5 m"),
        )
        if any(row.get(key) is not None for row in scenes)
    ]
    bottom = grid[1, :].subgridspec(1, 2 if quality else 1)
    axes = figure.add_subplot(bottom[0])
    positions = np.arange(len(scenes))
    ate = [_number(row.get("ate_percent_of_path")) for row in scenes]
    ratio = [_number(row.get("path_length_ratio")) for row in scenes]
    axes.bar(positions - 0.2, ate, width=0.4, color="C3", label="ATE [% of path]")
    axes.set_ylabel("ATE [% of path]")
    labels = [row["scene"] for row in scenes]
    axes.set_xticks(positions, labels, fontsize=7, rotation=12, ha="right")
    ratio_axes = axes.twinx()
    ratio_axes.bar(positions + 0.2, ratio, width=0.4, color="C0", label="length ratio")
    ratio_axes.axhline(1.0, color="C0", lw=0.8, ls=":")
    ratio_axes.set_ylabel("path length, estimate / truth")
    # headroom above the bars for the legend, drawn on the twin axes (on top of both)
    axes.set_ylim(0, 1.35 * _finite_max(ate, 1.0))
    ratio_axes.set_ylim(0, 1.35 * _finite_max(ratio, 1.0))
    handles = [*axes.get_legend_handles_labels()[0], *ratio_axes.get_legend_handles_labels()[0]]
    ratio_axes.legend(handles=handles, loc="upper left", fontsize=7, ncol=2)
    if quality:
        axes = figure.add_subplot(bottom[1])
        width = 0.8 / len(quality)
        for k, (key, label) in enumerate(quality):
            values = [_number(row.get(key)) for row in scenes]
            axes.bar(positions + (k - (len(quality) - 1) / 2) * width, values, width, label=label)
        axes.set_xticks(positions, labels, fontsize=7, rotation=12, ha="right")
        values = [_number(row.get(key)) for key, _ in quality for row in scenes]
        axes.set_ylim(0, 1.35 * _finite_max(values, 1.0))
        axes.legend(loc="upper left", fontsize=7, ncol=2 if len(scenes) > 1 else 1)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _width(fmt: str) -> int:
    """The field width of a format spec such as "7.2f" or "5d"."""
    return int(fmt.rstrip("dfs").split(".")[0])


def _finite_max(values: list[float], floor: float) -> float:
    """The largest finite value, at least floor."""
    finite = [v for v in values if np.isfinite(v)]
    return max([floor, *finite])


def _number(value) -> float:
    return float("nan") if value is None else float(value)
