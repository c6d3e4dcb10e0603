"""Per-frame diagnostics of a deployed scene: one FrameRecord per incoming frame, written as
`frames.csv` and drawn as `diagnostics.png`.

The online module (`continual_slam.lit.online`) fills the records while it drives; the
deployment job adds the ground-truth steps where the scene has ground truth and writes both
files. A value a frame does not have (a skipped frame's step, a learner that did not adapt on
it) is None in the record and an empty cell in the CSV.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.evaluation.depth_metrics import DepthScore

#: why the online loop skips an incoming frame (`continual_slam.adaptation.input_guard` and the
#: min-distance gate): undecodable image, timestamp not after the last, image of another size or
#: with non-finite pixels, driven less than min_distance_m since the last used frame
SKIP_REASONS = ("unreadable", "bad_timestamp", "bad_image", "min_distance")


@dataclass
class CycleLosses:
    """Total loss (photometric + smoothness + velocity + the strategy's extra terms) of a
    learner's first and last update cycle on one frame, and the optimiser steps it took
    (update_cycles, fewer with adaptive cycles or skipped faults; None in older records)."""

    first: float
    last: float
    steps: int | None = None


@dataclass
class FrameRecord:
    """What the online loop did with one incoming frame of a scene.

    skip_reason: None for a used frame, else one of SKIP_REASONS; speed_mps: the reading the loop
    used (after the input guard's replacement; the raw reading of a frame the guard rejected);
    driven_m: speed-integrated distance since the previous used frame; step_translation_m,
    step_rotation_deg: the odometry step T_prev_cur (previous used frame -> this one);
    median_depth_m: median of the odometry learner's last-cycle depth of the step's target
    (frame t-1 of the triplet); losses: per adapting learner, keyed by its name; step_seconds:
    wall time of the frame's step (pose, updates and SLAM backend); gt_step_*: the same step
    from the ground truth; depth_score: the median depth's map scored against the scene's
    ground-truth depth (None without one); addon_counts: how much each add-on counter
    (`ContinualStrategy.addon_counters`) rose over the frame's updates.
    """

    frame_index: int
    skip_reason: str | None = None
    timestamp_s: float | None = None
    speed_mps: float | None = None
    driven_m: float | None = None
    step_translation_m: float | None = None
    step_rotation_deg: float | None = None
    median_depth_m: float | None = None
    losses: dict[str, CycleLosses] = field(default_factory=dict)
    step_seconds: float | None = None
    gt_step_translation_m: float | None = None
    gt_step_rotation_deg: float | None = None
    depth_score: DepthScore | None = None
    addon_counts: dict[str, int] = field(default_factory=dict)

    @property
    def used(self) -> bool:
        return self.skip_reason is None

    def to_dict(self) -> dict:
        """Plain values, for in-scene checkpoints loadable with weights_only=True."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> FrameRecord:
        values = dict(values)
        values["losses"] = {name: CycleLosses(**l) for name, l in values["losses"].items()}
        if values.get("depth_score") is not None:
            values["depth_score"] = DepthScore(**values["depth_score"])
        return cls(**values)


def mean_update_steps(records: Sequence[FrameRecord]) -> dict[str, float]:
    """Per learner, the mean optimiser steps over the used frames it adapted on (records without
    a step count are left out; a learner without any is absent)."""
    steps: dict[str, list[int]] = {}
    for record in records:
        for name, losses in record.losses.items():
            if losses.steps is not None:
                steps.setdefault(name, []).append(losses.steps)
    return {name: float(np.mean(values)) for name, values in steps.items()}


def addon_count_totals(records: Sequence[FrameRecord]) -> dict[str, int]:
    """Each add-on counter's rise over the scene (the frames' addon_counts summed)."""
    totals: dict[str, int] = {}
    for record in records:
        for key, count in record.addon_counts.items():
            totals[key] = totals.get(key, 0) + int(count)
    return totals


def step_motion(T_prev_cur: np.ndarray) -> tuple[float, float]:
    """Translation norm (m) and rotation angle (deg) of a (4, 4) rigid transform."""
    T = np.asarray(T_prev_cur, np.float64)
    cos_angle = np.clip((np.trace(T[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(T[:3, 3])), float(np.degrees(np.arccos(cos_angle)))


def with_ground_truth_steps(
    records: Sequence[FrameRecord], gt_T_world_cam: np.ndarray
) -> list[FrameRecord]:
    """Copies of the records with gt_step_* filled for every used frame after the first used
    one, from the scene's ground-truth poses (N, 4, 4) indexed by frame index."""
    gt = np.asarray(gt_T_world_cam, np.float64)
    result, previous = [], None
    for record in records:
        if record.used and previous is not None:
            T_prev_cur = np.linalg.inv(gt[previous]) @ gt[record.frame_index]
            translation_m, rotation_deg = step_motion(T_prev_cur)
            record = replace(
                record, gt_step_translation_m=translation_m, gt_step_rotation_deg=rotation_deg
            )
        if record.used:
            previous = record.frame_index
        result.append(record)
    return result


_LEADING = (
    "frame_index",
    "timestamp_s",
    "used",
    "skip_reason",
    "speed_mps",
    "driven_m",
    "step_translation_m",
    "step_rotation_deg",
    "gt_step_translation_m",
    "gt_step_rotation_deg",
    "median_depth_m",
)
#: the depth columns, from FrameRecord.depth_score: abs rel as predicted (metric) and after
#: median scaling, and the median scaling factor
_DEPTH = ("abs_rel", "abs_rel_median_scaled", "depth_scale_factor")
#: the values a skipped frame never has
_USED_ONLY = (
    "driven_m",
    "step_translation_m",
    "step_rotation_deg",
    "median_depth_m",
    "depth_score",
    "step_seconds",
    "gt_step_translation_m",
    "gt_step_rotation_deg",
)


def frames_table(
    records: Sequence[FrameRecord], learners: Sequence[str]
) -> tuple[list[str], list[list]]:
    """Column names and one row per record (None for an empty cell), the depth columns
    `abs_rel`, `abs_rel_median_scaled`, `depth_scale_factor` (of the depth the row's
    median_depth_m describes), the loss columns `<learner>_loss_first_cycle` /
    `<learner>_loss_last_cycle` and the optimiser steps `<learner>_update_steps` in the order
    of `learners`, and a column per add-on counter the records hold (`<learner>_<addon>_<name>`,
    the frame's rise; empty for a frame without updates).

    Raises ValueError for records that cannot come from one scene: frame indices not
    increasing, an unknown skip reason, a skipped frame with a step, loss or depth, or a loss of
    a learner not in `learners`."""
    columns = [*_LEADING, *_DEPTH]
    for name in learners:
        columns += [f"{name}_loss_first_cycle", f"{name}_loss_last_cycle", f"{name}_update_steps"]
    counters = sorted({key for record in records for key in record.addon_counts})
    columns += [*counters, "step_seconds"]
    rows, previous = [], None
    for record in records:
        where = f"frame record {record.frame_index}"
        if previous is not None and record.frame_index <= previous:
            raise ValueError(f"{where}: frame indices must increase (previous {previous})")
        previous = record.frame_index
        if record.skip_reason is not None and record.skip_reason not in SKIP_REASONS:
            raise ValueError(
                f"{where}: skip reason {record.skip_reason!r} is not one of {SKIP_REASONS}"
            )
        if not record.used:
            present = [n for n in _USED_ONLY if getattr(record, n) is not None]
            present += ["losses"] if record.losses else []
            if present:
                raise ValueError(
                    f"{where} is skipped ({record.skip_reason}) but has {', '.join(present)}"
                )
        unknown = sorted(set(record.losses) - set(learners))
        if unknown:
            raise ValueError(f"{where}: losses of {unknown}, not among the learners {learners}")
        row = [
            record.frame_index,
            record.timestamp_s,
            int(record.used),
            record.skip_reason,
            *(getattr(record, name) for name in _LEADING[4:]),
            *_depth_cells(record.depth_score),
        ]
        for name in learners:
            losses = record.losses.get(name)
            row += [None] * 3 if losses is None else [losses.first, losses.last, losses.steps]
        row += [record.addon_counts.get(key) for key in counters]
        row.append(record.step_seconds)
        rows.append(row)
    return columns, rows


def _depth_cells(score: DepthScore | None) -> list[float | None]:
    if score is None:
        return [None] * len(_DEPTH)
    return [score.metric["abs_rel"], score.median_scaled["abs_rel"], score.scale_factor]


def write_frames_csv(path: Path, records: Sequence[FrameRecord], learners: Sequence[str]) -> None:
    """`frames.csv`: the frames_table, floats at full precision (repr), None as an empty cell."""
    columns, rows = frames_table(records, learners)
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(
            ["" if v is None else repr(float(v)) if isinstance(v, float) else v for v in row]
        )
    atomic_write_bytes(Path(path), text.getvalue().encode())


def plot_frame_diagnostics(
    path: Path, records: Sequence[FrameRecord], learners: Sequence[str], title: str
) -> None:
    """`diagnostics.png`: per frame index, the first / last cycle loss of each learner, the
    estimated step length against the ground truth's and the speed-integrated distance, the
    median depth, and the depth's abs rel against the ground truth (metric and median-scaled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames_table(records, learners)  # the same validation as the CSV
    used = [r for r in records if r.used]

    def series(values) -> tuple[list[int], list[float]]:
        pairs = [(r.frame_index, v) for r, v in zip(used, values, strict=True) if v is not None]
        return [p[0] for p in pairs], [p[1] for p in pairs]

    figure, (loss_axes, step_axes, depth_axes, error_axes) = plt.subplots(
        4, 1, figsize=(8, 11), sharex=True
    )
    for i, name in enumerate(learners):
        for cycle, style in (("first", ":"), ("last", "-")):
            x, y = series(
                getattr(r.losses[name], cycle) if name in r.losses else None for r in used
            )
            loss_axes.plot(x, y, style, color=f"C{i}", marker=".", label=f"{name} ({cycle} cycle)")
    if not learners:
        loss_axes.text(0.5, 0.5, "no adapting learner", ha="center", transform=loss_axes.transAxes)
    loss_axes.set_ylabel("total loss")
    for attribute, style, label in (
        ("gt_step_translation_m", "k--", "ground truth"),
        ("step_translation_m", "C0-", "estimate"),
        ("driven_m", "C2:", "speed x time"),
    ):
        x, y = series(getattr(r, attribute) for r in used)
        if x:
            step_axes.plot(x, y, style, marker=".", label=label)
    step_axes.set_ylabel("step length [m]")
    x, y = series(r.median_depth_m for r in used)
    depth_axes.plot(x, y, "C1-", marker=".")
    depth_axes.set_ylabel("median depth [m]")
    scores = [r.depth_score for r in used]
    for view, style, label in (
        ("metric", "C3-", "metric"),
        ("median_scaled", "C4:", "median-scaled"),
    ):
        x, y = series(None if s is None else getattr(s, view)["abs_rel"] for s in scores)
        if x:
            error_axes.plot(x, y, style, marker=".", label=label)
    if not any(s is not None for s in scores):
        error_axes.text(
            0.5, 0.5, "no ground-truth depth", ha="center", transform=error_axes.transAxes
        )
    error_axes.set_ylabel("depth abs rel")
    error_axes.set_xlabel("frame index")
    for axes in (loss_axes, step_axes, error_axes):
        if axes.get_legend_handles_labels()[0]:
            axes.legend(loc="best", fontsize="small")
    for axes in (loss_axes, step_axes, depth_axes, error_axes):
        axes.grid(alpha=0.3)
    skipped = [r.frame_index for r in records if not r.used]
    loss_axes.set_title(f"{title}: {len(used)} frames used, {len(skipped)} skipped")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


__all__ = [
    "SKIP_REASONS",
    "CycleLosses",
    "FrameRecord",
    "frames_table",
    "plot_frame_diagnostics",
    "step_motion",
    "with_ground_truth_steps",
    "write_frames_csv",
]
