"""The protocol's tables: the paper's own numbers give the paper's best / second best marks."""

import csv
import io

import pytest

from continual_slam.evaluation.protocol.plan import protocol_streams
from continual_slam.evaluation.protocol.report import (
    aq_table,
    differences_table,
    errors_table,
    rq_table,
    update_cycles_table,
)
from continual_slam.evaluation.tables import Replicated, rank_marks

ENVIRONMENT = {"k1": "kitti", "k2": "kitti", "r1": "robotcar", "r2": "robotcar"}
STRATEGIES = ["fixed", "expert", "general", "dual"]
LENGTHS_M = [10.0, 20.0]
# Table 2 of the paper in its row order, (t_err, r_err) per strategy; None where it prints --.
TABLE_3 = [
    [(130.74, 26.35), (2.50, 0.37), (7.21, 1.26), (2.50, 0.37)],
    [(170.76, 13.37), (28.94, 5.63), (29.05, 5.49), (28.94, 5.63)],
    [(None, None), (3.66, 0.73), (14.14, 1.79), (3.24, 0.54)],
    [(None, None), (32.56, 6.08), (34.79, 6.64), (30.13, 5.87)],
    [(164.77, 25.07), (45.20, 5.62), (8.48, 1.79), (4.85, 1.59)],
    [(200.14, 28.94), (15.91, 4.93), (16.02, 4.98), (20.50, 4.77)],
    [(None, None), (15.82, 2.50), (9.37, 2.21), (7.48, 1.63)],
    [(None, None), (14.89, 4.62), (12.24, 4.38), (16.41, 4.58)],
]
# Its marks (B bold, S underlined), t then r per strategy.
TABLE_3_MARKS = [
    "-- BB SS BB",
    "-- BS SB BS",
    "-- SS -- BB",
    "-- SS -- BB",
    "-- -- SS BB",
    "-- BS S- -B",
    "-- -- SS BB",
    "-- S- BB -S",
]
MARK = {"B": "best", "S": "second", "-": ""}


def _paper_errors():
    streams = protocol_streams("c", ["k1", "r1"], ["k1", "r1", "k2", "r2"], ENVIRONMENT)
    rows = streams.table_streams
    errors = {strategy: {} for strategy in STRATEGIES}
    for (stream, _), values in zip(rows, TABLE_3, strict=True):
        for strategy, (t, r) in zip(STRATEGIES, values, strict=True):
            errors[strategy][stream] = {"t_err_percent": t, "r_err_deg_per_100m": r}
    return rows, errors


def test_rank_marks_share_a_mark_between_equal_printed_values_and_skip_missing_ones():
    assert rank_marks([2.501, 7.2, 2.499, None, 9.0], ".2f", False) == [
        "best",
        "second",
        "best",
        "",
        "",
    ]
    assert rank_marks([0.1, 0.3, 0.2], ".3f", True) == ["", "best", "second"]
    assert rank_marks([None, 1.0], ".2f", True) == ["", "best"]


def test_the_error_table_marks_each_row_as_the_paper_does():
    rows, errors = _paper_errors()
    table = errors_table(rows, errors, STRATEGIES, LENGTHS_M)
    assert table.columns[:5] == [
        "Used for",
        "Previous scenes",
        "Current scene",
        "fixed t_err [%]",
        "fixed r_err [deg/100m]",
    ]
    for r, expected in enumerate(TABLE_3_MARKS):
        letters = expected.replace(" ", "")
        assert table.marks[r][3:] == [MARK[letter] for letter in letters], f"row {r}"
    assert table.rows[4][:3] == ["RQ", "c -> k1 -> r1", "k2"]
    markdown = table.to_markdown()
    assert "| AQ | c | k1 | 130.74 | 26.35 | **2.50** | **0.37** | _7.21_ | _1.26_ |" in markdown
    assert "| AQ | c -> r1 | k1 | -- | -- | _3.66_ |" in markdown
    assert "KITTI segment lengths used: 10, 20 m" in markdown
    assert "1 run: single values" in markdown
    parsed = list(csv.reader(io.StringIO(table.to_csv())))
    assert parsed[0][:2] == ["Replicate", "Used for"]
    assert parsed[1][4:6] == ["130.74", "26.35"] and parsed[3][4:6] == ["", ""]


def test_aq_and_rq_tables_mark_the_papers_best_and_second_and_skip_a_fixed_strategy():
    scores = {
        "fixed": {"aq_trans": 0.0, "aq_rot": 0.890, "rq_trans": 0.0, "rq_rot": 0.0},
        "expert": {"aq_trans": 0.831, "aq_rot": 0.982, "rq_trans": -0.152, "rq_rot": -0.0095},
        "general": {"aq_trans": 0.787, "aq_rot": 0.979, "rq_trans": -0.0144, "rq_rot": -0.0005},
        "dual": {"aq_trans": 0.848, "aq_rot": 0.983, "rq_trans": -0.0073, "rq_rot": -0.0004},
        "broken": None,
    }
    aq = aq_table(scores, LENGTHS_M)
    assert [row[1:] for row in aq.marks] == [
        ["", ""],
        ["second"] * 2,
        ["", ""],
        ["best"] * 2,
        ["", ""],
    ]
    assert aq.rows[4] == ["broken", Replicated((None,)), Replicated((None,))]
    assert aq.columns == ["Strategy", "AQ_trans", "AQ_rot"]  # one run: no interval
    rq = rq_table(scores, ["fixed"], LENGTHS_M)
    assert rq.rows[0] == ["fixed", Replicated((None,)), Replicated((None,))]
    assert rq.rows[1][1].values[0] == pytest.approx(-152.0)
    assert rq.rows[3][2].values[0] == pytest.approx(-0.4)
    assert [row[1:] for row in rq.marks] == [
        ["", ""],
        ["", ""],
        ["second"] * 2,
        ["best"] * 2,
        ["", ""],
    ]
    assert "| dual | **-7.3** | **-0.4** |" in rq.to_markdown()
    assert "fixed: no adaptation" in rq.to_markdown()


def test_the_update_cycle_table_ranks_each_error_column():
    stream = ("c", "k1")
    rows = [
        {"update_cycles": c, "relative_fps": fps, "errors": {stream: e}}
        for c, fps, e in [
            (1, 1.0, {"t_err_percent": 34.37, "r_err_deg_per_100m": 6.70}),
            (5, 0.24, {"t_err_percent": 2.50, "r_err_deg_per_100m": 0.37}),
            (6, 0.20, {"t_err_percent": 2.84, "r_err_deg_per_100m": 0.40}),
        ]
    ]
    rows.append(
        {
            "update_cycles": 5,
            "adaptive_threshold": 0.005,
            "update_steps_mean": 2.4,
            "relative_fps": 0.41,
            "errors": {stream: {"t_err_percent": 3.10, "r_err_deg_per_100m": 0.52}},
        }
    )
    table = update_cycles_table("dual", rows, [stream], LENGTHS_M)
    assert table.columns == [
        "Updates",
        "Relative FPS",
        "Steps per frame",
        "c -> k1 t_err [%]",
        "c -> k1 r_err",
    ]
    marks = [row[3:] for row in table.marks]
    assert marks == [["", ""], ["best"] * 2, ["second"] * 2, ["", ""]]
    assert table.marks[0][1] == table.marks[0][2] == ""  # speed and steps are reported
    markdown = table.to_markdown()
    assert "| 5 | 0.24 | 5.00 | **2.50** | **0.37** |" in markdown  # fixed: c steps
    assert "| at most 5, adaptive 0.005 | 0.41 | 2.40 | 3.10 | 0.52 |" in markdown


def test_tables_are_written_as_markdown_and_csv(tmp_path):
    rows, errors = _paper_errors()
    errors_table(rows, errors, STRATEGIES, LENGTHS_M).write(tmp_path / "tables", "errors")
    assert (tmp_path / "tables" / "errors.md").read_text().startswith("### ")
    assert (
        (tmp_path / "tables" / "errors.csv")
        .read_text()
        .splitlines()[0]
        .startswith("Replicate,Used for")
    )


def _replicated_scores():
    """Three replicates of two strategies' scores."""
    dual = [(0.80, 0.90, 0.010, 0.002), (0.70, 0.95, 0.020, 0.001), (0.90, 0.85, 0.000, 0.003)]
    expert = [(0.60, 0.80, -0.10, -0.01), (0.75, 0.90, -0.05, -0.02), (0.70, 0.70, 0.01, 0.0)]
    names = ("aq_trans", "aq_rot", "rq_trans", "rq_rot")
    return {
        "dual": [dict(zip(names, v, strict=True)) for v in dual],
        "expert": [dict(zip(names, v, strict=True)) for v in expert],
    }


def test_replicated_cells_print_mean_and_std_with_intervals_and_every_run():
    aq = aq_table(_replicated_scores(), LENGTHS_M)
    assert aq.columns == [
        "Strategy",
        "AQ_trans",
        "AQ_trans 95 % CI",
        "AQ_trans per run",
        "AQ_rot",
        "AQ_rot 95 % CI",
        "AQ_rot per run",
    ]
    markdown = aq.to_markdown()
    # dual AQ_trans 0.8 ± 0.1, CI 0.8 ± 4.303 * 0.1 / sqrt(3) = [0.552, 1.048]
    assert "| dual | **0.800 ± 0.100** | [0.552, 1.048] | 0.800, 0.700, 0.900 |" in markdown
    assert "3 runs (replicates): mean ± sample standard deviation." in markdown
    parsed = list(csv.reader(io.StringIO(aq.to_csv())))
    assert parsed[0] == ["Replicate", "Strategy", "AQ_trans", "AQ_rot"]
    assert parsed[1:4] == [
        ["0", "dual", "0.8", "0.9"],
        ["1", "dual", "0.7", "0.95"],
        ["2", "dual", "0.9", "0.85"],
    ]
    assert len(parsed) == 1 + 2 * 3


def test_paired_differences_of_dual_to_each_baseline():
    table = differences_table("dual", _replicated_scores(), [], LENGTHS_M)
    assert table.columns == [
        "Baseline",
        "Score",
        "dual - baseline",
        "95 % CI",
        "per run",
        "dual better",
    ]
    rows = {(row[0], row[1]): row for row in table.rows}
    # AQ_trans: 0.2, -0.05, 0.2 -> mean 0.117, dual better in 2 of 3
    assert rows[("expert", "AQ_trans")][2] == "0.117"
    assert rows[("expert", "AQ_trans")][4] == "0.200, -0.050, 0.200"
    assert rows[("expert", "AQ_trans")][5] == "2 of 3"
    # RQ_trans x 10^-3: 110, 70, -10 -> mean 56.7
    assert rows[("expert", "RQ_trans x 10^-3")][2] == "56.7"
    assert rows[("expert", "RQ_trans x 10^-3")][5] == "2 of 3"
    fixed = differences_table(
        "dual",
        {**_replicated_scores(), "fixed": _replicated_scores()["expert"]},
        ["fixed"],
        LENGTHS_M,
    )
    assert [row[1] for row in fixed.rows if row[0] == "fixed"] == ["AQ_trans", "AQ_rot"]


def test_one_run_prints_single_values_without_interval():
    scores = {s: v[:1] for s, v in _replicated_scores().items()}
    table = differences_table("dual", scores, [], LENGTHS_M)
    assert table.columns == ["Baseline", "Score", "dual - baseline", "dual better"]
    assert table.rows[0] == ["expert", "AQ_trans", "0.200", "1 of 1"]
    assert "1 run" in table.to_markdown() and "±" not in aq_table(scores, LENGTHS_M).to_markdown()
