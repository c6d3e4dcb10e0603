"""The rotation carried over a scene change, read from a protocol folder's frames.csv files, and
its table.json rendered into the docs."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from scripts.rotation_carryover import main as carryover_main

from continual_slam.cli.main import main
from continual_slam.evaluation.carryover import carryover_rows

COLUMNS = [
    "frame_index",
    "used",
    "step_rotation_deg",
    "gt_step_rotation_deg",
    "median_depth_m",
]


def _scene(folder: Path, rotations: list[float], truths: list[float], ate_m: float) -> None:
    folder.mkdir(parents=True)
    with (folder / "frames.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        writer.writerow([0, 1, "", "", ""])  # the first frame has no step
        writer.writerow([1, 0, "", "", ""])  # a skipped frame
        for i, (rotation, truth) in enumerate(zip(rotations, truths, strict=True)):
            writer.writerow([i + 2, 1, rotation, truth, 40.0 - i])
    metrics = {"ate_m": ate_m, "path_length_m": 30.0}
    (folder / "metrics.json").write_text(json.dumps(metrics))


def _protocol(tmp_path: Path) -> Path:
    """One replicate of `expert` on c -> r1 -> k1: r1 ends turning at 3 deg/frame in truth
    and 5 in the estimate, which keeps predicting 5 deg/frame on k1's straight road."""
    root = tmp_path / "protocol"
    run = root / "replicate_0" / "runs" / "expert_c5" / "r1-k1" / "scenes"
    _scene(run / "00_robotcar_like_0", [1.0] * 20 + [5.0] * 10, [1.0] * 20 + [3.0] * 10, 2.0)
    _scene(run / "01_kitti_like_0", [5.0] * 20 + [1.0] * 10, [0.0] * 30, 9.0)
    return root


def test_the_rows_average_the_last_and_first_frames_of_the_two_scenes(tmp_path):
    rows = carryover_rows(_protocol(tmp_path), ["expert", "dual"])
    assert len(rows) == 1  # no dual run in the folder
    row = rows[0]
    assert (row.replicate, row.strategy) == (0, "expert")
    assert row.previous_end_deg == pytest.approx(5.0)
    assert row.previous_end_truth_deg == pytest.approx(3.0)
    assert row.next_start_deg == pytest.approx(5.0) and row.next_start_truth_deg == 0.0
    assert row.next_depth_early_m == pytest.approx(39.0)  # the second used frame's
    assert row.next_depth_later_m == pytest.approx(16.0)  # the 25th
    assert row.next_ate_m == 9.0 and row.next_ate_percent == pytest.approx(30.0)


def test_the_script_writes_a_table_that_render_puts_into_the_docs(tmp_path):
    root = tmp_path / "repo"
    out = root / "docs" / "results" / "carry"
    assert carryover_main([str(_protocol(tmp_path)), "--out", str(out)]) == 0
    (root / "README.md").write_text(
        "<!-- results:carry:table begin -->\n<!-- results:carry:table end -->\n"
    )
    assert main(["results", "render", "--root", str(root)]) == 0
    text = (root / "README.md").read_text()
    assert "| 0 | expert | 5.00 | 3.00 | 5.00 | 0.00 | 39.0 | 16.0 | 9.00 | 30.0 |" in text
    assert "from `docs/results/carry/table.json`" in text
    assert "python scripts/rotation_carryover.py" in text
    assert main(["results", "render", "--check", "--root", str(root)]) == 0


def test_the_script_refuses_a_folder_without_runs(tmp_path, capsys):
    assert carryover_main([str(tmp_path), "--out", str(tmp_path / "out")]) == 1
    assert "no finished r1-k1 runs" in capsys.readouterr().err
