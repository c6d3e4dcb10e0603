"""The protocol's tables (paper Tables 2-5, plus paired differences) as Markdown and CSV.

Every number of a table is a `Replicated` cell: one value per replicate of the protocol. Markdown
prints it as "mean ± std" (the single value with one replicate), CSV writes one row per
replicate, so every raw value is kept. AQ / RQ also get a 95 % Student-t interval and the
per-replicate values, and `differences_table` pairs a reference strategy (dual) with each
baseline replicate by replicate; `depth_forgetting_table` gives the BWT / FWT of the held-out
depth along the protocol's longest stream the same way.

Ranks compare the means as printed, so equal printed numbers share a mark (the paper bolds
B_expert and CL-SLAM alike where both give 2.50); missing values (None) are printed "--" and
never ranked. `build_tables` makes every table from protocol.json's content alone (a
`ProtocolResult`), which is how
`cslam results render` regenerates the README's tables.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from continual_slam.evaluation.continual_metrics import Stream, format_stream
from continual_slam.evaluation.kitti_metric import STEP_FRAMES
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.statistics import paired_difference, summarize
from continual_slam.evaluation.tables import (
    MARK_LEGEND,
    Interval,
    PerRun,
    Replicated,
    Table,
    rank_marks,
    replicated,
)

ERROR_FORMAT, AQ_FORMAT, RQ_FORMAT, FPS_FORMAT = ".2f", ".3f", ".1f", ".2f"
STEPS_FORMAT, FORGETTING_FORMAT = ".2f", ".3f"
RQ_SCALE = 1e3  # RQ printed x 10^-3, as in the paper
SCORE_NAMES = ("aq_trans", "aq_rot", "rq_trans", "rq_rot")
SCORE_LABELS = {
    "aq_trans": "AQ_trans",
    "aq_rot": "AQ_rot",
    "rq_trans": "RQ_trans x 10^-3",
    "rq_rot": "RQ_rot x 10^-3",
}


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


def replicates_note(count: int) -> str:
    if count == 1:
        return "1 run: single values, no spread or confidence interval."
    return f"{count} runs (replicates): mean ± sample standard deviation."


def _as_list(value) -> list:
    """One replicate's value (a mapping or None) as a one-element list; lists unchanged."""
    return list(value) if isinstance(value, list | tuple) else [value]


def _count(cells: Sequence) -> int:
    return max((len(c.values) for c in cells if isinstance(c, Replicated)), default=1)


def errors_table(
    rows: Sequence[tuple[Stream, str]],
    errors: Mapping[str, Mapping[Stream, Mapping | Sequence[Mapping]]],
    strategies: Sequence[str],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Table 2: per stream (previous scenes, current scene) t_err and r_err of every strategy,
    ranked within the row (lower is better). errors[strategy][stream]: the measured errors of
    one replicate, or a list of them, one per replicate."""
    columns = ["Used for", "Previous scenes", "Current scene"]
    for strategy in strategies:
        columns += [f"{strategy} t_err [%]", f"{strategy} r_err [deg/100m]"]
    table_rows = []
    for stream, used_for in rows:
        cells: list = [used_for, format_stream(stream[:-1]), stream[-1]]
        for strategy in strategies:
            measured = _as_list(errors[strategy][stream])
            cells += [
                replicated([m["t_err_percent"] for m in measured]),
                replicated([m["r_err_deg_per_100m"] for m in measured]),
            ]
        table_rows.append(cells)
    formats = {3 + i: ERROR_FORMAT for i in range(2 * len(strategies))}
    count = _count([c for row in table_rows for c in row])
    table = Table(
        "Translation and rotation error on the last scene of each stream",
        columns,
        table_rows,
        formats,
        notes=[
            "t_err in %, r_err in deg/100 m, lower is better; " + MARK_LEGEND + " per row "
            "(by the mean).",
            replicates_note(count),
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


def _score_values(scores, strategy: str, name: str, scale: float = 1.0) -> Replicated:
    per_replicate = _as_list(scores[strategy])
    return replicated([None if s is None else s[name] * scale for s in per_replicate])


@dataclass(frozen=True)
class ScoreColumn:
    """A column of Replicated cells in a score table: its label, which way is better, whether
    it also gets a 95 % interval and every replicate's value (`spread`, shown with two
    replicates or more), and whether it ranks the table's `unranked` rows too (`rank_all`)."""

    label: str
    higher_is_better: bool = True
    spread: bool = True
    rank_all: bool = False


def _replicated_table(
    title: str,
    key_columns: Sequence[str],
    columns: Sequence[ScoreColumn],
    rows: Sequence[tuple[Sequence[str], Sequence[Replicated]]],
    fmt: str,
    notes: list[str],
    unranked: Sequence[int] = (),
) -> Table:
    """Rows of key texts (`key_columns`) then one Replicated cell per column of `columns`, each
    printed mean ± std and ranked by its mean over the rows not in `unranked` (row indices;
    every row in a `rank_all` column)."""
    count = max((len(cell.values) for _, cells in rows for cell in cells), default=1)
    names, formats, ranked = list(key_columns), {}, []
    for column in columns:
        names.append(column.label)
        formats[len(names) - 1] = fmt
        ranked.append((len(names) - 1, column))
        if count >= 2 and column.spread:
            names += [f"{column.label} 95 % CI", f"{column.label} per run"]
            formats[len(names) - 2] = formats[len(names) - 1] = fmt
    table_rows = []
    for keys, cells in rows:
        row: list = list(keys)
        for column, cell in zip(columns, cells, strict=True):
            row.append(cell)
            if count >= 2 and column.spread:
                row += [Interval(summarize(cell.values).ci95), PerRun(cell.values)]
        table_rows.append(row)
    if count >= 2 and any(column.spread for column in columns):
        notes = [*notes, "95 % CI: Student t over the replicates."]
    table = Table(title, names, table_rows, formats, notes=[*notes, replicates_note(count)])
    table.marks = [[""] * len(names) for _ in table_rows]
    for c, column in ranked:
        rows_ranked = [r for r in range(len(table_rows)) if column.rank_all or r not in unranked]
        marks = rank_marks([table_rows[r][c] for r in rows_ranked], fmt, column.higher_is_better)
        for r, mark in zip(rows_ranked, marks, strict=True):
            table.marks[r][c] = mark
    return table


def _score_table(
    title: str,
    names: Sequence[str],
    scores: Mapping[str, Mapping | Sequence[Mapping | None] | None],
    blank: Sequence[str],
    scale: float,
    fmt: str,
    notes: list[str],
) -> Table:
    """Per strategy the mean ± std of each score; with two replicates or more also its 95 %
    interval and every replicate's value. Strategies in `blank` print "--"."""
    rows = []
    for strategy in scores:
        cells = []
        for name in names:
            cell = _score_values(scores, strategy, name, scale)
            if strategy in blank:
                cell = Replicated((None,) * len(cell.values))
            cells.append(cell)
        rows.append(([strategy], cells))
    columns = [ScoreColumn(SCORE_LABELS[name]) for name in names]
    return _replicated_table(title, ["Strategy"], columns, rows, fmt, notes)


def aq_table(scores: Mapping, segment_lengths_m: Sequence[float]) -> Table:
    """Table 3: AQ_trans and AQ_rot per strategy (higher is better). scores[strategy]: the
    continual scores of one replicate (or None), or a list of them."""
    return _score_table(
        "Adaptation quality (AQ)",
        ("aq_trans", "aq_rot"),
        scores,
        [],
        1.0,
        AQ_FORMAT,
        [
            "Higher is better; " + MARK_LEGEND + " (by the mean). -- where a stream has no error.",
            _lengths_note(segment_lengths_m),
        ],
    )


def rq_table(
    scores: Mapping, non_adapting: Sequence[str], segment_lengths_m: Sequence[float]
) -> Table:
    """Table 4: RQ_trans and RQ_rot x 10^-3 per strategy (higher is better); strategies that
    never adapt get "--" (their RQ is zero by construction, as the paper notes)."""
    notes = ["Higher is better; " + MARK_LEGEND + " (by the mean)."]
    if non_adapting:
        notes.append(f"{', '.join(non_adapting)}: no adaptation, so RQ is meaningless (--).")
    return _score_table(
        "Retention quality (RQ)",
        ("rq_trans", "rq_rot"),
        scores,
        non_adapting,
        RQ_SCALE,
        RQ_FORMAT,
        [*notes, _lengths_note(segment_lengths_m)],
    )


def differences_table(
    reference: str,
    scores: Mapping[str, Sequence[Mapping | None]],
    non_adapting: Sequence[str],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Per baseline and score: reference minus baseline, paired replicate by replicate (same
    scenes and seed), its mean, 95 % interval and in how many replicates the reference is
    better (higher scores are better). RQ of a non-adapting strategy is left out."""
    rows = []
    count = len(_as_list(scores[reference]))
    for baseline in scores:
        if baseline == reference:
            continue
        for name in SCORE_NAMES:
            if name.startswith("rq") and baseline in non_adapting:
                continue
            scale = RQ_SCALE if name.startswith("rq") else 1.0
            a = _score_values(scores, reference, name, scale).values
            b = _score_values(scores, baseline, name, scale).values
            paired = paired_difference(a, b, higher_is_better=True)
            fmt = RQ_FORMAT if name.startswith("rq") else AQ_FORMAT
            row = [baseline, SCORE_LABELS[name], format_cell(paired.summary.mean, fmt)]
            if count >= 2:
                row += [
                    Interval(paired.summary.ci95).text(fmt),
                    PerRun(tuple(paired.differences)).text(fmt),
                ]
            row.append(f"{paired.a_better} of {paired.summary.n}")
            rows.append(row)
    columns = ["Baseline", "Score", f"{reference} - baseline"]
    if count >= 2:
        columns += ["95 % CI", "per run"]
    columns.append(f"{reference} better")
    notes = [
        f"Paired differences {reference} minus baseline over the replicates (the same scenes and "
        "adaptation seed); positive: "
        + reference
        + " scores higher (better)."
        + (" 95 % CI: Student t over the paired differences." if count >= 2 else ""),
        replicates_note(count),
        _lengths_note(segment_lengths_m),
    ]
    return Table(
        f"Paired differences, {reference} minus each baseline",
        columns,
        rows,
        {},
        notes=notes,
        right_aligned=set(range(2, len(columns))),
    )


#: the depth-forgetting table's transfer columns: (error, transfer, label, higher is better)
FORGETTING_COLUMNS = (
    ("abs_rel", "bwt", "BWT abs rel", False),
    ("abs_rel", "fwt", "FWT abs rel", False),
    ("a1", "bwt", "BWT a1", True),
    ("a1", "fwt", "FWT a1", True),
)


def depth_forgetting_table(section: Mapping, non_adapting: Sequence[str] = ()) -> Table:
    """Per strategy, for the learner whose weights carry over (its `kept_learner`), BWT and FWT
    of abs rel and a1 over the replicates and the abs rel of the last row per environment.
    section: protocol.json's `depth_forgetting` (evaluation.protocol.forgetting); strategies in
    `non_adapting` keep their start networks, so their transfers are not ranked."""
    environments = list(section["environments"])
    rows, unranked = [], []
    for strategy, entry in section["strategies"].items():
        learner = entry["kept_learner"]
        errors = entry["learners"][learner]
        cells = [
            replicated(errors[e][transfer]["values"]) for e, transfer, _, _ in FORGETTING_COLUMNS
        ]
        cells += [replicated(errors["abs_rel"]["last_row"][env]["values"]) for env in environments]
        if strategy in non_adapting:
            unranked.append(len(rows))
        rows.append(([strategy, learner], cells))
    columns = [ScoreColumn(label, higher) for _, _, label, higher in FORGETTING_COLUMNS]
    columns += [
        ScoreColumn(f"{env} abs rel", False, spread=False, rank_all=True) for env in environments
    ]
    stream, row_names = list(section["stream"]), list(section["rows"])
    notes = [
        f"Depth of each held-out environment along {format_stream(stream)}, before the first "
        f"scene and after each ({', '.join(row_names)}): GEM's backward and forward transfer "
        "with environments as tasks. BWT: the last row minus the row right after the "
        "environment was last trained on; FWT: the row before its first scene minus the start "
        "row; each averaged over the environments it is defined for (-- where none).",
        "abs rel: lower is better (a positive BWT is forgetting); a1 (delta < 1.25): higher is "
        f"better (a negative BWT is forgetting); {MARK_LEGEND} (by the mean).",
        "Learner: the strategy's learner whose weights carry over from scene to scene. The "
        f"last columns: each environment's abs rel after the last scene ({row_names[-1]}).",
    ]
    fixed = [strategy for strategy in section["strategies"] if strategy in non_adapting]
    if fixed:
        notes.append(
            f"{', '.join(fixed)}: no adaptation, its networks never change (transfers not ranked)."
        )
    return _replicated_table(
        "Depth forgetting on held-out frames",
        ["Strategy", "Learner"],
        columns,
        rows,
        FORGETTING_FORMAT,
        notes,
        unranked,
    )


#: the depth accuracy matrix's errors: protocol.json key and column label
MATRIX_ERRORS = (("abs_rel", "abs rel"), ("a1", "a1"))


def depth_matrix_table(section: Mapping) -> Table:
    """The depth accuracy matrix itself, for each strategy's learner whose weights carry over:
    one row per point of the stream (before the first scene, after each), one column per
    held-out environment and error, mean ± std over the replicates. section: protocol.json's
    `depth_forgetting`. Unranked: the rows are stages of one stream, not rivals."""
    environments = list(section["environments"])
    columns = ["Strategy", "Learner", "After"]
    formats = {}
    for _, label in MATRIX_ERRORS:
        for env in environments:
            columns.append(f"{env} {label}")
            formats[len(columns) - 1] = FORGETTING_FORMAT
    rows = []
    for strategy, entry in section["strategies"].items():
        learner = entry["kept_learner"]
        errors = entry["learners"][learner]
        for r, after in enumerate(section["rows"]):
            row: list = [strategy, learner, after]
            for error, _ in MATRIX_ERRORS:
                matrices = errors[error]["matrices"]  # None for a replicate without depth
                row += [
                    replicated([None if m is None else m[r][e] for m in matrices])
                    for e in range(len(environments))
                ]
            rows.append(row)
    count = len(section["replicates"])
    notes = [
        f"Depth of each held-out environment along {format_stream(list(section['stream']))}: "
        "'start' before the first scene, then after each scene (the rows BWT and FWT of the "
        "depth-forgetting table are computed from). abs rel: lower is better; a1 "
        "(delta < 1.25): higher is better. Not ranked: the rows are stages of one stream.",
        "Learner: the strategy's learner whose weights carry over from scene to scene.",
        replicates_note(count),
    ]
    return Table("Depth accuracy matrix on held-out frames", columns, rows, formats, notes=notes)


def format_cell(value: float | None, fmt: str) -> str:
    return "--" if value is None else format(value, fmt)


def update_cycles_table(
    strategy: str,
    rows: Sequence[Mapping],
    streams: Sequence[Stream],
    segment_lengths_m: Sequence[float],
) -> Table:
    """Table 5: per update-cycle count c (exactly c, or at most c with adaptive cycles) its
    relative frames per second, optimiser steps per learner and frame, and the errors on each
    ablation stream. rows: {"update_cycles", "relative_fps", "errors": {stream: measured}} and
    optionally "adaptive_threshold" and "update_steps_mean", the values of one replicate or
    lists of them (one per replicate); a fixed row without step counts takes c steps."""
    columns = ["Updates", "Relative FPS", "Steps per frame"]
    for stream in streams:
        columns += [f"{format_stream(stream)} t_err [%]", f"{format_stream(stream)} r_err"]
    table_rows = []
    for row in rows:
        cycles, threshold = row["update_cycles"], row.get("adaptive_threshold")
        steps = row.get("update_steps_mean")
        if threshold is None:
            label = str(cycles)
            steps = [cycles if s is None else s for s in _as_list(steps)]
        else:
            label = f"at most {cycles}, adaptive {threshold:g}"
        cells: list = [label, replicated(row["relative_fps"]), replicated(steps)]
        for stream in streams:
            measured = _as_list(row["errors"][stream])
            cells += [
                replicated([m["t_err_percent"] for m in measured]),
                replicated([m["r_err_deg_per_100m"] for m in measured]),
            ]
        table_rows.append(cells)
    formats = {
        1: FPS_FORMAT,
        2: STEPS_FORMAT,
        **{3 + i: ERROR_FORMAT for i in range(2 * len(streams))},
    }
    count = _count([c for row in table_rows for c in row])
    table = Table(
        f"Update cycles c of {strategy}",
        columns,
        table_rows,
        formats,
        notes=[
            "Relative FPS: adapted frames per second over that of the first row. Steps per "
            "frame: optimiser steps per learner and adapted frame (adaptive: the update cycles "
            "stop once a step lowered the loss by less than that fraction). t_err in %, "
            "r_err in deg/100 m; " + MARK_LEGEND + " per error column (by the mean).",
            replicates_note(count),
            _lengths_note(segment_lengths_m),
        ],
    )
    _mark_columns(table, list(range(3, len(columns))), higher_is_better=False)
    return table


def _stream(text: str) -> Stream:
    return tuple(text.split(" -> "))


def build_tables(result: ProtocolResult) -> dict[str, Table]:
    """Every table of a protocol run: errors, aq, rq, differences (where the reference strategy
    ran with a baseline), update_cycles (where the ablation ran), depth_forgetting (where the
    runs scored held-out depth, stream.heldout_scenes, with depth_matrix beside it)."""
    strategies = list(result.strategies)
    lengths_m = list(result.segment_lengths_m)
    replicates = result.replicates
    non_adapting = list(result.non_adapting_strategies)
    rows = [(tuple(stream), used_for) for stream, used_for in result.table_rows]
    errors = {
        s: {
            stream: [rep.errors[s][format_stream(stream)] for rep in replicates]
            for stream, _ in rows
        }
        for s in strategies
    }
    scores = {s: [rep.scores[s] for rep in replicates] for s in strategies}
    tables = {
        "errors": errors_table(rows, errors, strategies, lengths_m),
        "aq": aq_table(scores, lengths_m),
        "rq": rq_table(scores, non_adapting, lengths_m),
    }
    reference = result.reference_strategy
    if reference in strategies and len(strategies) > 1:
        tables["differences"] = differences_table(reference, scores, non_adapting, lengths_m)
    ablation = result.ablation or {}
    if ablation.get("rows"):
        streams = [_stream(s) for s in ablation["streams"]]
        ablation_rows = [
            {
                "update_cycles": row["update_cycles"],
                "adaptive_threshold": row.get("adaptive_threshold"),
                "update_steps_mean": row.get("update_steps_mean"),
                "relative_fps": row["relative_fps"],
                "errors": {_stream(s): v for s, v in row["errors"].items()},
            }
            for row in ablation["rows"]
        ]
        tables["update_cycles"] = update_cycles_table(
            ablation["strategy"], ablation_rows, streams, lengths_m
        )
    forgetting = result.depth_forgetting or {}
    if forgetting.get("strategies"):
        tables["depth_forgetting"] = depth_forgetting_table(forgetting, non_adapting)
        tables["depth_matrix"] = depth_matrix_table(forgetting)
    return tables
