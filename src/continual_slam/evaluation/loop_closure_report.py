"""What loop closure buys, over replicates of a loop scene: one row per run and the mean.

Each run folder holds one `python train.py experiment=loop` run (one scene, slam=gtsam) whose
summary.json row gives the odometry's and the optimised path's ATE, the loops' precision and
recall against the true revisits and the map's F-score at 0.5 m with and without the loops.
The notes hold the issue's targets, checked against the mean.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from continual_slam.evaluation.run_comparison import scene_metrics
from continual_slam.evaluation.statistics import summarize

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
)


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
    mean = {header: s.mean for (header, _, _), s in zip(COLUMNS, means, strict=True)}
    return {
        "title": "Loop closure over replicates",
        "columns": ["Run (scene)", *(header for header, _, _ in COLUMNS)],
        "rows": rows,
        "notes": [
            f"{len(runs)} runs (replicates: other scene instances and seeds); ATE unaligned, as "
            "the method is metric. Loop precision: accepted loops within 2 m and 15 deg by the "
            "ground truth; revisits recalled: passes through an earlier place with a true "
            "accepted loop.",
            "Targets (issue 31), on the mean: odometry ATE at most 10 % of the path "
            f"({_met(mean['ATE odometry (% of path)'], 10.0, below=True)}), loop closure at "
            "least halves it "
            f"({_met(mean['ATE closed / odometry'], 0.5, below=True)}) to at most 3 % "
            f"({_met(mean['ATE closed (% of path)'], 3.0, below=True)}), precision 1.0 "
            f"({_met(mean['Loop precision'], 1.0, below=False)}), the map's F-score at 0.5 m "
            "higher after closure ("
            + _met(
                _difference(mean["Map F@0.5 m, closed"], mean["Map F@0.5 m, odometry"]),
                0.0,
                below=False,
                strict=True,
            )
            + ").",
        ],
    }


def _text(value: float | None, fmt: str) -> str:
    """A cell as text (the table mixes numbers with mean ± std): "--" when missing."""
    return "--" if value is None else format(value, fmt)


def _difference(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def _met(value: float | None, bound: float, below: bool, strict: bool = False) -> str:
    if value is None:
        return "not measured"
    if strict:
        return "met" if (value < bound if below else value > bound) else "not met"
    return "met" if (value <= bound if below else value >= bound) else "not met"
