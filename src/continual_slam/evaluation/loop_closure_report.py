"""What loop closure buys, over replicates of a loop scene: one row per run and the mean.

Each run folder holds one `python train.py experiment=loop` run (one scene, slam=gtsam) whose
summary.json row gives the odometry's and the optimised path's ATE, the loops' precision and
recall against the true revisits and the map's F-score at 0.5 m with and without the loops; its
scene folder (loops.json, trajectory.txt, ground_truth.txt) the worst accepted loop's pair error
after closure (`loop_metrics.loop_pair_errors`).
The notes hold the demonstration's targets (TARGETS), checked on the mean and run by run.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from continual_slam.evaluation.loop_metrics import loop_pair_errors
from continual_slam.evaluation.run_comparison import scene_metrics
from continual_slam.evaluation.statistics import summarize
from continual_slam.evaluation.trajectory_io import read_kitti_poses

#: (header, format, value of a scene row)
COLUMNS = (
    ("Path (m)", ".1f", lambda m: m.get("path_length_m")),
    ("ATE odometry (% of path)", ".1f", lambda m: _percent(m.get("ate_m_odometry"), m)),
    ("ATE closed (% of path)", ".1f", lambda m: m.get("ate_percent_of_path")),
    ("ATE closed / odometry", ".2f", lambda m: _ratio(m.get("ate_m"), m.get("ate_m_odometry"))),
    ("Loops accepted", ".0f", lambda m: m.get("loops_accepted")),
    ("Loop precision", ".2f", lambda m: m.get("loop_precision")),
    ("Revisits recalled", ".2f", lambda m: m.get("revisit_recall")),
    ("Revisit frames recalled", ".2f", lambda m: m.get("loop_recall")),
    ("Map F@0.5 m, odometry", ".2f", lambda m: m.get("map_odometry_fscore_50cm")),
    ("Map F@0.5 m, closed", ".2f", lambda m: m.get("map_fscore_50cm")),
    ("Worst loop pair error (m)", ".2f", lambda m: m.get("loop_pair_error_max_m")),
)


HEADERS = tuple(header for header, _, _ in COLUMNS)

#: what experiment=loop should show: (description, value of a row by header, bound, sense)
TARGETS = (
    (
        "odometry ATE at most 10 % of the path",
        lambda m: m["ATE odometry (% of path)"],
        10.0,
        "at most",
    ),
    ("loop closure at least halves it", lambda m: m["ATE closed / odometry"], 0.5, "at most"),
    ("to at most 3 % of the path", lambda m: m["ATE closed (% of path)"], 3.0, "at most"),
    ("loop precision 1.0", lambda m: m["Loop precision"], 1.0, "at least"),
    (
        "the map's F-score at 0.5 m higher after closure",
        lambda m: _difference(m["Map F@0.5 m, closed"], m["Map F@0.5 m, odometry"]),
        0.0,
        "above",
    ),
)


def _targets_note(rows: list[dict], mean: dict) -> str:
    """Each target's verdict on the mean and how many runs meet it."""
    parts = []
    for description, value, bound, sense in TARGETS:
        verdict = _meets(value(mean), bound, sense)
        met = sum(_meets(value(row), bound, sense) == "met" for row in rows)
        parts.append(f"{description} (mean: {verdict}; {met} of {len(rows)} runs)")
    return "Targets: " + ", ".join(parts) + "."


def _meets(value: float | None, bound: float, sense: str) -> str:
    if value is None:
        return "not measured"
    holds = {"at most": value <= bound, "at least": value >= bound, "above": value > bound}
    return "met" if holds[sense] else "not met"


def _percent(ate_m: float | None, metrics: dict) -> float | None:
    path_m = metrics.get("path_length_m")
    return None if ate_m is None or not path_m else 100.0 * ate_m / path_m


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


def loop_closure_table(runs: Sequence[Path]) -> dict:
    """table.json's content (title, columns, rows, formats, notes) for the loop runs."""
    rows, values = [], []
    for run in runs:
        scenes = scene_metrics(Path(run))
        if len(scenes) != 1:
            raise ValueError(f"{run}: a loop run has one scene, this one has {len(scenes)}")
        ((name, metrics),) = scenes.items()
        if "loops_accepted" not in metrics:
            raise ValueError(f"{run}: scene {name} did not run through slam=gtsam")
        metrics = {**metrics, "loop_pair_error_max_m": worst_loop_pair_error(run / "scenes" / name)}
        cells = [column(metrics) for _, _, column in COLUMNS]
        values.append(cells)
        rows.append([name, *(_text(v, fmt) for v, (_, fmt, _) in zip(cells, COLUMNS, strict=True))])
    means = [summarize([row[c] for row in values]) for c in range(len(COLUMNS))]
    rows.append(
        [
            f"mean ± std ({len(runs)} runs)",
            *(
                _text(s.mean, fmt) + (f" ± {s.std:{fmt}}" if s.n > 1 else "")
                for s, (_, fmt, _) in zip(means, COLUMNS, strict=True)
            ),
        ]
    )
    return {
        "title": "Loop closure over replicates",
        "columns": ["Run (scene)", *HEADERS],
        "rows": rows,
        "notes": [
            f"{len(runs)} runs (replicates: other scene instances and seeds); ATE unaligned, as "
            "the method is metric. Loop precision: accepted loops within 2 m and 15 deg by the "
            "ground truth; revisits recalled: passes through an earlier place with a true "
            "accepted loop; worst loop pair error: of the accepted loops, the largest distance "
            "between where the closed path puts a loop's later camera relative to its earlier "
            "one and where the ground truth does.",
            _targets_note(
                [dict(zip(HEADERS, cells, strict=True)) for cells in values],
                dict(zip(HEADERS, (m.mean for m in means), strict=True)),
            ),
        ],
    }


def worst_loop_pair_error(scene_dir: Path) -> float | None:
    """The largest `loop_pair_errors` of the scene's accepted loops (m), from its folder (loops'
    `key_earlier` / `key_later`: positions among the used frames, the rows of trajectory.txt and
    ground_truth.txt); None without accepted loops or without the files (no ground truth)."""
    files = [scene_dir / name for name in ("loops.json", "trajectory.txt", "ground_truth.txt")]
    if not all(path.is_file() for path in files):
        return None
    loops = json.loads(files[0].read_text())["loops"]
    pairs = [(l["key_earlier"], l["key_later"]) for l in loops if l["reason"] == "accepted"]
    if not pairs:
        return None
    T_world_cam, T_world_cam_true = (read_kitti_poses(path) for path in files[1:])
    return max(loop_pair_errors(pairs, T_world_cam, T_world_cam_true))


def _text(value: float | None, fmt: str) -> str:
    """A cell as text (the table mixes numbers with mean ± std): "--" when missing."""
    return "--" if value is None else format(value, fmt)


def _difference(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b
