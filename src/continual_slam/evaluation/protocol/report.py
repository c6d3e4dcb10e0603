"""The protocol's tables (paper Tables 3-6) as Markdown with best / second best marked, and CSV.

Ranks compare the values as printed, so equal printed numbers share a mark (the paper bolds
B_expert and CL-SLAM alike where both give 2.50); missing values (None) are printed "--" and
never ranked.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.evaluation.continual_metrics import Stream, format_stream
from continual_slam.evaluation.kitti_metric import STEP_FRAMES

BEST, SECOND = "best", "second"
MARKDOWN_MARKS = {BEST: "**{}**", SECOND: "_{}_", "": "{}"}
MARK_LEGEND = "**bold**: best, _italic_: second best"
ERROR_FORMAT, AQ_FORMAT, RQ_FORMAT, FPS_FORMAT = ".2f", ".3f", ".1f", ".2f"
RQ_SCALE = 1e3  # RQ printed x 10^-3, as in the paper


@dataclass
class Table:
    """Column names and rows of cells (str, int, float or None); `formats` maps a column index
    to the format of its numbers, `marks` holds "best" / "second" / "" per cell."""

    title: str
    columns: list[str]
    rows: list[list]
    formats: dict[int, str]
    marks: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def cell_text(self, row: int, column: int) -> str:
        value = self.rows[row][column]
        if value is None:
            return "--"
        text = format(value, self.formats[column]) if column in self.formats else str(value)
        mark = self.marks[row][column] if self.marks else ""
        return MARKDOWN_MARKS[mark].format(text)

    def to_markdown(self) -> str:
        align = ["---:" if i in self.formats else ":---" for i in range(len(self.columns))]
        lines = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |"]
        lines.append("| " + " | ".join(align) + " |")
        for r in range(len(self.rows)):
            cells = [self.cell_text(r, c) for c in range(len(self.columns))]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", *self.notes] if self.notes else []
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """Plain values at full precision; empty cells for missing values."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow(["" if value is None else value for value in row])
        return out.getvalue()

    def write(self, folder: Path, name: str) -> None:
        """folder/name.md and folder/name.csv."""
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(folder / f"{name}.md", self.to_markdown().encode())
        atomic_write_bytes(folder / f"{name}.csv", self.to_csv().encode())


def rank_marks(values: Sequence[float | None], fmt: str, higher_is_better: bool) -> list[str]:
    """ "best" for every value equal (as printed with `fmt`) to the best one, "second" for the
    next printed value, "" otherwise and for None."""
    printed = [None if v is None else float(format(v, fmt)) for v in values]
    distinct = sorted({p for p in printed if p is not None}, reverse=higher_is_better)
    marks = {value: mark for value, mark in zip(distinct, (BEST, SECOND), strict=False)}
    return ["" if p is None else marks.get(p, "") for p in printed]


def _mark_columns(table: Table, columns: Sequence[int], higher_is_better: bool) -> None:
    """Rank each of `columns` over the rows."""
    if not table.marks:
        table.marks = [[""] * len(table.columns) for _ in table.rows]
    for c in columns:
        marks = rank_marks([row[c] for row in table.rows], table.formats[c], higher_is_better)
        for r, mark in enumerate(marks):
            table.marks[r][c] = mark


def _lengths_note(segment_lengths_m: Sequence[float]) -> str:
    lengths = ", ".join(f"{length:g}" for length in segment_lengths_m)
    return f"KITTI segment lengths used: {lengths} m (a start every {STEP_FRAMES} used frames)."


def errors_table(
    rows: Sequence[tuple[Stream, str]],
    errors: Mapping[str, Mapping[Stream, Mapping]],
    strategies: Sequence[str],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Table 3: per stream (previous scenes, current scene) t_err and r_err of every strategy,
    ranked within the row (lower is better)."""
    columns = ["Used for", "Previous scenes", "Current scene"]
    for strategy in strategies:
        columns += [f"{strategy} t_err [%]", f"{strategy} r_err [deg/100m]"]
    table_rows = []
    for stream, used_for in rows:
        cells: list = [used_for, format_stream(stream[:-1]), stream[-1]]
        for strategy in strategies:
            measured = errors[strategy][stream]
            cells += [measured["t_err_percent"], measured["r_err_deg_per_100m"]]
        table_rows.append(cells)
    formats = {3 + i: ERROR_FORMAT for i in range(2 * len(strategies))}
    table = Table(
        "Translation and rotation error on the last scene of each stream",
        columns,
        table_rows,
        formats,
        notes=[
            "t_err in %, r_err in deg/100 m, lower is better; " + MARK_LEGEND + " per row.",
            _lengths_note(segment_lengths_m),
        ],
    )
    table.marks = [[""] * len(columns) for _ in table_rows]
    for r, cells in enumerate(table_rows):
        for offset in (0, 1):  # t_err columns, then r_err columns
            indices = [3 + 2 * i + offset for i in range(len(strategies))]
            marks = rank_marks([cells[c] for c in indices], ERROR_FORMAT, higher_is_better=False)
            for c, mark in zip(indices, marks, strict=True):
                table.marks[r][c] = mark
    return table


def aq_table(scores: Mapping[str, Mapping | None], segment_lengths_m: Sequence[float]) -> Table:
    """Table 4: AQ_trans and AQ_rot per strategy (higher is better)."""
    rows = [
        [strategy, *(None if s is None else s[key] for key in ("aq_trans", "aq_rot"))]
        for strategy, s in scores.items()
    ]
    table = Table(
        "Adaptation quality (AQ)",
        ["Strategy", "AQ_trans", "AQ_rot"],
        rows,
        {1: AQ_FORMAT, 2: AQ_FORMAT},
        notes=[
            "Higher is better; " + MARK_LEGEND + ". -- where a stream has no error.",
            _lengths_note(segment_lengths_m),
        ],
    )
    _mark_columns(table, [1, 2], higher_is_better=True)
    return table


def rq_table(
    scores: Mapping[str, Mapping | None],
    non_adapting: Sequence[str],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Table 5: RQ_trans and RQ_rot x 10^-3 per strategy (higher is better); strategies that
    never adapt get "--" (their RQ is zero by construction, as the paper notes)."""
    rows = []
    for strategy, s in scores.items():
        if s is None or strategy in non_adapting:
            rows.append([strategy, None, None])
        else:
            rows.append([strategy, s["rq_trans"] * RQ_SCALE, s["rq_rot"] * RQ_SCALE])
    notes = ["Higher is better; " + MARK_LEGEND + "."]
    if non_adapting:
        notes.append(f"{', '.join(non_adapting)}: no adaptation, so RQ is meaningless (--).")
    table = Table(
        "Retention quality (RQ)",
        ["Strategy", "RQ_trans x 10^-3", "RQ_rot x 10^-3"],
        rows,
        {1: RQ_FORMAT, 2: RQ_FORMAT},
        notes=[*notes, _lengths_note(segment_lengths_m)],
    )
    _mark_columns(table, [1, 2], higher_is_better=True)
    return table


def update_cycles_table(
    strategy: str,
    rows: Sequence[Mapping],
    streams: Sequence[Stream],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Table 6: per update-cycle count c its relative frames per second and the errors on each
    ablation stream. rows: {"update_cycles", "relative_fps", "errors": {stream: measured}}."""
    columns = ["Updates", "Relative FPS"]
    for stream in streams:
        columns += [f"{format_stream(stream)} t_err [%]", f"{format_stream(stream)} r_err"]
    table_rows = []
    for row in rows:
        cells: list = [row["update_cycles"], row["relative_fps"]]
        for stream in streams:
            measured = row["errors"][stream]
            cells += [measured["t_err_percent"], measured["r_err_deg_per_100m"]]
        table_rows.append(cells)
    formats = {0: "d", 1: FPS_FORMAT, **{2 + i: ERROR_FORMAT for i in range(2 * len(streams))}}
    table = Table(
        f"Update cycles c of {strategy}",
        columns,
        table_rows,
        formats,
        notes=[
            "Relative FPS: adapted frames per second over that of the first row. t_err in %, "
            "r_err in deg/100 m; " + MARK_LEGEND + " per error column.",
            _lengths_note(segment_lengths_m),
        ],
    )
    _mark_columns(table, list(range(2, len(columns))), higher_is_better=False)
    return table
