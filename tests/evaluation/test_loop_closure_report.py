"""The loop-closure table over replicates of experiment=loop, from the runs' summary.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from continual_slam.evaluation.loop_closure_report import loop_closure_table
from continual_slam.evaluation.protocol.render import CommittedResult
from continual_slam.evaluation.trajectory_io import format_kitti_poses


def _run(folder, ate_m_odometry: float, ate_m: float, precision: float) -> object:
    row = {
        "scene": f"00_loop_{folder.name}",
        "path_length_m": 200.0,
        "ate_m_odometry": ate_m_odometry,
        "ate_m": ate_m,
        "ate_percent_of_path": 100.0 * ate_m / 200.0,
        "loops_accepted": 2,
        "loop_precision": precision,
        "revisit_recall": 1.0,
        "loop_recall": 0.1,
        "map_odometry_fscore_50cm": 0.4,
        "map_fscore_50cm": 0.6,
    }
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"scenes": [row]}))
    return folder


def test_one_row_per_run_then_the_mean_and_the_targets(tmp_path):
    runs = [_run(tmp_path / "a", 16.0, 4.0, 1.0), _run(tmp_path / "b", 12.0, 8.0, 1.0)]
    table = loop_closure_table(runs)
    assert [row[0] for row in table["rows"]] == ["00_loop_a", "00_loop_b", "mean ± std (2 runs)"]
    assert table["rows"][0][2:5] == ["8.0", "2.0", "0.25"]  # % of the path, closed / odometry
    assert table["rows"][2][2] == "7.0 ± 1.4"
    targets = table["notes"][1]
    assert targets == (
        "Targets: odometry ATE at most 10 % of the path (mean: met; 2 of 2 runs), loop closure "
        "at least halves it (mean: met; 1 of 2 runs), to at most 3 % of the path (mean: met; "
        "1 of 2 runs), loop precision 1.0 (mean: met; 2 of 2 runs), the map's F-score at 0.5 m "
        "higher after closure (mean: met; 2 of 2 runs)."
    )
    markdown = CommittedResult("table.json", table).tables()["table"].to_markdown()
    assert "| 00_loop_b | 200.0 | 6.0 | 4.0 | 0.67 |" in markdown
    assert table["rows"][0][-1] == "--"  # no scene folder: no loop pair error


def test_the_worst_loop_pair_error_comes_from_the_scene_folder(tmp_path):
    run = _run(tmp_path / "a", 16.0, 4.0, 1.0)
    scene = run / "scenes" / "00_loop_a"
    scene.mkdir(parents=True)
    truth = np.tile(np.eye(4), (4, 1, 1))
    truth[:, 2, 3] = [0.0, 1.0, 2.0, 0.5]  # the last frame comes back near the first
    estimate = truth.copy()
    estimate[3, 2, 3] = 1.5  # the closed path leaves it 1 m off
    (scene / "ground_truth.txt").write_text(format_kitti_poses(truth))
    (scene / "trajectory.txt").write_text(format_kitti_poses(estimate))
    loops = [  # keys: positions among the used frames (frames 0, 2, 4, 6)
        {
            "frame_earlier": 0,
            "frame_later": 6,
            "key_earlier": 0,
            "key_later": 3,
            "reason": "accepted",
        },
        {
            "frame_earlier": 2,
            "frame_later": 6,
            "key_earlier": 1,
            "key_later": 3,
            "reason": "photometric_inconsistent",
        },
    ]
    (scene / "loops.json").write_text(json.dumps({"loops": loops}))
    assert loop_closure_table([run])["rows"][0][-1] == "1.00"


def test_a_run_without_the_pose_graph_is_refused(tmp_path):
    folder = tmp_path / "odometry"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"scenes": [{"scene": "x"}]}))
    with pytest.raises(ValueError, match="did not run through slam=gtsam"):
        loop_closure_table([folder])
