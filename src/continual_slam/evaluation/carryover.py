"""What a stream's previous scene leaves in the odometry: rotation carried over a scene change.

Reads a protocol run folder's per-frame diagnostics (frames.csv, evaluation.frame_diagnostics)
for a two-scene run such as c -> r1 -> k1 and compares, per replicate and strategy, the
predicted rotation per frame with the ground truth's at the end of the previous scene and at
the start of the next one, with the next scene's median predicted depth and its ATE. A network
that keeps predicting the previous scene's last turn on a straight road shows there.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class CarryoverRow:
    """One replicate and strategy: mean |rotation| per used frame (deg) of the estimate and the
    truth over the last frames of the previous scene and the first frames of the next, the next
    scene's median predicted depth (m) early and later, and its ATE (m, % of path)."""

    replicate: int
    strategy: str
    previous_end_deg: float
    previous_end_truth_deg: float
    next_start_deg: float
    next_start_truth_deg: float
    next_depth_early_m: float | None
    next_depth_later_m: float | None
    next_ate_m: float
    next_ate_percent: float | None


def _used_rows(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [r for r in rows if r["used"] == "1" and r["step_rotation_deg"] != ""]


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([float(r[key]) for r in rows]))


def _depth(rows: list[dict], index: int) -> float | None:
    values = [float(r["median_depth_m"]) for r in rows if r["median_depth_m"] != ""]
    return values[index] if len(values) > index else None


def _ate_percent(metrics: dict) -> float | None:
    if metrics.get("ate_percent_of_path") is not None:
        return float(metrics["ate_percent_of_path"])
    length = metrics.get("path_length_m")  # metrics.json of runs before ate_percent_of_path
    return 100.0 * float(metrics["ate_m"]) / length if length else None


def carryover_table(rows: list[CarryoverRow], previous: str, following: str) -> dict:
    """The rows as a table.json content: title, columns, rows, formats (by column index)."""
    columns = [
        "Replicate",
        "Strategy",
        f"{previous} last frames: rotation (deg/frame)",
        f"{previous} truth",
        f"{following} first frames: rotation (deg/frame)",
        f"{following} truth",
        f"{following} median depth early (m)",
        f"{following} median depth later (m)",
        f"{following} ATE (m)",
        f"{following} ATE (% of path)",
    ]
    body = [
        [
            row.replicate,
            row.strategy,
            row.previous_end_deg,
            row.previous_end_truth_deg,
            row.next_start_deg,
            row.next_start_truth_deg,
            row.next_depth_early_m,
            row.next_depth_later_m,
            row.next_ate_m,
            row.next_ate_percent,
        ]
        for row in rows
    ]
    formats = {2: ".2f", 3: ".2f", 4: ".2f", 5: ".2f", 6: ".1f", 7: ".1f", 8: ".2f", 9: ".1f"}
    return {
        "title": f"Rotation carried from {previous} into {following}",
        "columns": columns,
        "rows": body,
        "formats": formats,
    }


def carryover_rows(
    protocol_dir: Path,
    strategies: list[str],
    run_name: str = "r1-k1",
    update_cycles: int = 5,
    last_frames: int = 10,
    first_frames: int = 20,
) -> list[CarryoverRow]:
    """Rows for every replicate_<r>/runs/<strategy>_c<update_cycles>/<run_name>/ that holds
    its two scenes; early / later depth: the median depth of the next scene's 2nd and 25th
    used frame with a depth."""
    rows = []
    for replicate_dir in sorted(protocol_dir.glob("replicate_*")):
        replicate = int(replicate_dir.name.split("_")[1])
        for strategy in strategies:
            scenes_dir = replicate_dir / "runs" / f"{strategy}_c{update_cycles}" / run_name
            folders = sorted((scenes_dir / "scenes").glob("*/frames.csv"))
            if len(folders) != 2:
                continue
            previous, following = (_used_rows(path) for path in folders)
            metrics = json.loads((folders[1].parent / "metrics.json").read_text())
            end, start = previous[-last_frames:], following[:first_frames]
            rows.append(
                CarryoverRow(
                    replicate=replicate,
                    strategy=strategy,
                    previous_end_deg=_mean(end, "step_rotation_deg"),
                    previous_end_truth_deg=_mean(end, "gt_step_rotation_deg"),
                    next_start_deg=_mean(start, "step_rotation_deg"),
                    next_start_truth_deg=_mean(start, "gt_step_rotation_deg"),
                    next_depth_early_m=_depth(following, 1),
                    next_depth_later_m=_depth(following, 24),
                    next_ate_m=float(metrics["ate_m"]),
                    next_ate_percent=_ate_percent(metrics),
                )
            )
    return rows
