"""The protocol's tables: the paper's own numbers give the paper's best / second best marks."""

import csv
import io

import pytest

from continual_slam.evaluation.protocol.plan import protocol_streams
from continual_slam.evaluation.protocol.report import (
    aq_table,
    errors_table,
    rank_marks,
    rq_table,
    update_cycles_table,
)

ENVIRONMENT = {"k1": "kitti", "k2": "kitti", "r1": "robotcar", "r2": "robotcar"}
STRATEGIES = ["fixed", "expert", "general", "dual"]
LENGTHS_M = [10.0, 20.0]
# Table 3 of the paper in its row order, (t_err, r_err) per strategy; None where it prints --.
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
    parsed = list(csv.reader(io.StringIO(table.to_csv())))
    assert parsed[1][3:5] == ["130.74", "26.35"] and parsed[3][3:5] == ["", ""]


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
    assert aq.rows[4] == ["broken", None, None]
    rq = rq_table(scores, ["fixed"], LENGTHS_M)
    assert rq.rows[0] == ["fixed", None, None]
    assert rq.rows[1][1] == pytest.approx(-152.0) and rq.rows[3][2] == pytest.approx(-0.4)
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
    table = update_cycles_table("dual", rows, [stream], LENGTHS_M)
    assert table.columns == ["Updates", "Relative FPS", "c -> k1 t_err [%]", "c -> k1 r_err"]
    assert [row[2:] for row in table.marks] == [["", ""], ["best"] * 2, ["second"] * 2]
    assert table.marks[0][1] == ""  # the speed is reported, not ranked
    assert "| 5 | 0.24 | **2.50** | **0.37** |" in table.to_markdown()


def test_tables_are_written_as_markdown_and_csv(tmp_path):
    rows, errors = _paper_errors()
    errors_table(rows, errors, STRATEGIES, LENGTHS_M).write(tmp_path / "tables", "errors")
    assert (tmp_path / "tables" / "errors.md").read_text().startswith("### ")
    assert (tmp_path / "tables" / "errors.csv").read_text().splitlines()[0].startswith("Used for")
