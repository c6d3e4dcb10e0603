"""Two variants of a `python train.py` run compared over replicates, scene by scene.

Each variant is a list of run folders (one per replicate, e.g. seeds, in the same order for
both variants, so replicate r of one pairs with replicate r of the other); every folder's
`summary.json` gives the per-scene metrics. The table holds, per scene, each variant's mean ±
sample std of a metric with every replicate's value, and the paired difference (second minus
first) with its 95 % Student-t interval and in how many replicates the second is better.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from continual_slam.evaluation.statistics import paired_difference, summarize


def scene_metrics(run_dir: Path) -> dict[str, dict]:
    """{scene folder name: its metrics} from `run_dir/summary.json`."""
    path = run_dir / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found (is {run_dir} a finished train.py run?)")
    return {row["scene"]: row for row in json.loads(path.read_text())["scenes"]}


def _spread(values: Sequence[float]) -> str:
    summary = summarize(values)
    listed = ", ".join(f"{v:.1f}" for v in values)
    if summary.n < 2:
        return f"{summary.mean:.1f} (1 run)"
    return f"{summary.mean:.1f} ± {summary.std:.1f} ({listed})"


def comparison_table(
    variants: dict[str, list[Path]],
    metric: str = "ate_percent_of_path",
    metric_label: str = "ATE (% of path)",
    lower_is_better: bool = True,
) -> dict:
    """The table.json content (title, columns, rows, notes) comparing exactly two variants."""
    if len(variants) != 2:
        raise ValueError(f"compare exactly two variants, got {list(variants)}")
    (first, first_runs), (second, second_runs) = variants.items()
    if len(first_runs) != len(second_runs) or not first_runs:
        raise ValueError(
            f"each variant needs the same number (>= 1) of replicates, got {len(first_runs)} "
            f"for {first!r} and {len(second_runs)} for {second!r}"
        )
    first_metrics = [scene_metrics(run) for run in first_runs]
    second_metrics = [scene_metrics(run) for run in second_runs]
    scenes = list(first_metrics[0])
    runs = [*first_runs, *second_runs]
    for run, metrics in zip(runs, first_metrics + second_metrics, strict=True):
        if list(metrics) != scenes:
            raise ValueError(f"{run}: scenes {list(metrics)} differ from {scenes}")
    rows = []
    for scene in scenes:
        a = [float(m[scene][metric]) for m in first_metrics]
        b = [float(m[scene][metric]) for m in second_metrics]
        difference = paired_difference(b, a, higher_is_better=not lower_is_better)
        interval = difference.summary.ci95
        rows.append(
            [
                scene,
                _spread(a),
                _spread(b),
                f"{difference.summary.mean:+.1f}",
                "--" if interval is None else f"[{interval[0]:+.1f}, {interval[1]:+.1f}]",
                f"{difference.a_better}/{len(difference.differences)}",
            ]
        )
    return {
        "title": f"{metric_label}: {first} against {second}",
        "columns": [
            "Scene",
            f"{first}: mean ± std (each replicate)",
            f"{second}: mean ± std (each replicate)",
            f"{second} - {first}",
            "95 % interval",
            f"{second} better",
        ],
        "rows": rows,
        "notes": [
            f"{len(first_runs)} paired replicates per variant; {metric_label}, "
            + ("lower" if lower_is_better else "higher")
            + " is better; interval: Student-t over the paired differences."
        ],
    }
