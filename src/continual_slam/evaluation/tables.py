"""Tables of the docs and of the console as Markdown and CSV: columns, rows of cells (plain
values, or a `Replicated` value per replicate with its derived `Interval` and `PerRun` cells),
number formats and best / second-best marks. The protocol's tables
(`continual_slam.evaluation.protocol.report`), a run's scene table
(`continual_slam.evaluation.run_summary`) and the generated blocks of the docs use it.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.evaluation.statistics import summarize

BEST, SECOND = "best", "second"
MARKDOWN_MARKS = {BEST: "**{}**", SECOND: "_{}_", "": "{}"}
MARK_LEGEND = "**bold**: best, _italic_: second best"


@dataclass(frozen=True)
class Replicated:
    """One value (or None) per replicate; a Markdown cell prints mean ± sample std."""

    values: tuple[float | None, ...]

    @property
    def mean(self) -> float | None:
        return summarize(self.values).mean

    def text(self, fmt: str) -> str:
        summary = summarize(self.values)
        if summary.n == 0:
            return "--"
        text = format(summary.mean, fmt)
        if summary.n >= 2:
            text += f" ± {format(summary.std, fmt)}"
        if summary.n < len(self.values):
            text += f" ({summary.n} of {len(self.values)})"
        return text


@dataclass(frozen=True)
class Interval:
    """A derived cell: a confidence interval (or None); printed [low, high]."""

    bounds: tuple[float, float] | None

    def text(self, fmt: str) -> str:
        if self.bounds is None:
            return "--"
        return f"[{format(self.bounds[0], fmt)}, {format(self.bounds[1], fmt)}]"


@dataclass(frozen=True)
class PerRun:
    """A derived cell: every replicate's value, comma separated."""

    values: tuple[float | None, ...]

    def text(self, fmt: str) -> str:
        return ", ".join("--" if v is None else format(v, fmt) for v in self.values)


def replicated(values) -> Replicated:
    """A Replicated cell from one value or a sequence of values (one per replicate)."""
    if isinstance(values, Replicated):
        return values
    if values is None or isinstance(values, int | float):
        return Replicated((None if values is None else float(values),))
    return Replicated(tuple(None if v is None else float(v) for v in values))


@dataclass
class Table:
    """Column names and rows of cells (str, int, float, None, Replicated, Interval, PerRun);
    `formats` maps a column index to the format of its numbers, `marks` holds "best" / "second"
    / "" per cell. CSV leaves out Interval and PerRun columns and writes one row per replicate
    (with a "Replicate" column) where the table has Replicated cells."""

    title: str
    columns: list[str]
    rows: list[list]
    formats: dict[int, str]
    marks: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    right_aligned: set[int] = field(default_factory=set)  # text columns holding numbers

    def cell_text(self, row: int, column: int, marked: bool = True) -> str:
        """The cell as printed; `marked` wraps best / second best in Markdown emphasis."""
        value = self.rows[row][column]
        fmt = self.formats.get(column, "")
        if value is None:
            return "--"
        if isinstance(value, Replicated | Interval | PerRun):
            text = value.text(fmt)
        else:
            text = format(value, fmt) if column in self.formats else str(value)
        mark = self.marks[row][column] if self.marks and marked else ""
        return text if text == "--" else MARKDOWN_MARKS[mark].format(text)

    def to_markdown(self, heading: bool = True) -> str:
        """The table with its notes; `heading` puts "### title" first."""
        numeric = set(self.formats) | self.right_aligned
        align = ["---:" if i in numeric else ":---" for i in range(len(self.columns))]
        lines = [f"### {self.title}", ""] if heading else []
        lines += ["| " + " | ".join(self.columns) + " |", "| " + " | ".join(align) + " |"]
        for r in range(len(self.rows)):
            cells = [self.cell_text(r, c) for c in range(len(self.columns))]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", *self.notes] if self.notes else []
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """Plain values at full precision, one row per replicate; empty cells for missing
        values."""
        kept = [
            c
            for c in range(len(self.columns))
            if not any(isinstance(row[c], Interval | PerRun) for row in self.rows)
        ]
        replicates = max(
            (len(cell.values) for row in self.rows for cell in row if isinstance(cell, Replicated)),
            default=0,
        )
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        header = [self.columns[c] for c in kept]
        writer.writerow(["Replicate", *header] if replicates else header)

        def plain(value, r):
            if isinstance(value, Replicated):
                value = value.values[r] if r < len(value.values) else None
            return "" if value is None else value

        for row in self.rows:
            if not replicates:
                writer.writerow([plain(row[c], 0) for c in kept])
            for r in range(replicates):
                writer.writerow([r, *(plain(row[c], r) for c in kept)])
        return out.getvalue()

    def write(self, folder: Path, name: str) -> None:
        """folder/name.md and folder/name.csv."""
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(folder / f"{name}.md", self.to_markdown().encode())
        atomic_write_bytes(folder / f"{name}.csv", self.to_csv().encode())


def rank_marks(values: Sequence, fmt: str, higher_is_better: bool) -> list[str]:
    """ "best" for every value equal (as printed with `fmt`) to the best one, "second" for the
    next printed value, "" otherwise and for None. Replicated values rank by their mean."""
    means = [v.mean if isinstance(v, Replicated) else v for v in values]
    printed = [None if v is None else float(format(v, fmt)) for v in means]
    distinct = sorted({p for p in printed if p is not None}, reverse=higher_is_better)
    marks = {value: mark for value, mark in zip(distinct, (BEST, SECOND), strict=False)}
    return ["" if p is None else marks.get(p, "") for p in printed]
