"""A deployment run's summary: the printed table, summary.png, and its results in the docs
(`cslam results add` then `cslam results render`)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from continual_slam.cli.main import main
from continual_slam.evaluation.run_summary import format_summary_table
from continual_slam.evaluation.trajectory_io import format_kitti_poses
from continual_slam.evaluation.trajectory_metrics import scene_trajectory_metrics


def _straight_then_left(n: int = 20, step_m: float = 1.0) -> np.ndarray:
    """(n, 4, 4) T_world_cam: n // 2 steps forward, then a 90 degree turn and on."""
    poses, T = [], np.eye(4)
    for i in range(n):
        poses.append(T.copy())
        step = np.eye(4)
        step[2, 3] = step_m
        if i == n // 2:
            angle = -np.pi / 2  # about the camera's y (down) axis: a left turn
            step[:3, :3] = [
                [np.cos(angle), 0, np.sin(angle)],
                [0, 1, 0],
                [-np.sin(angle), 0, np.cos(angle)],
            ]
        T = T @ step
    return np.stack(poses)


def _run_folder(tmp_path: Path) -> Path:
    """A run folder as run_adaptation leaves it: two scenes, one estimated at 80 % scale."""
    run = tmp_path / "run"
    gt = _straight_then_left()
    rows = []
    for name, scale in (("00_kitti_like_0", 1.0), ("01_robotcar_like_0", 0.8)):
        pred = gt.copy()
        pred[:, :3, 3] *= scale
        folder = run / "scenes" / name
        folder.mkdir(parents=True)
        (folder / "trajectory.txt").write_text(format_kitti_poses(pred))
        (folder / "ground_truth.txt").write_text(format_kitti_poses(gt))
        metrics = scene_trajectory_metrics(gt, pred)
        rows.append({"scene": name, **metrics, "frames_used": len(gt), "seconds_per_frame": 0.5})
    summary = {
        "scenes": rows,
        "git": {"commit": "fedcba9876543210fedcba9876543210fedcba98", "dirty": False},
        "command": "python train.py",
        "wall_seconds": 600.0,
        "compute_seconds": 600.0,
    }
    (run / "summary.json").write_text(json.dumps(summary))
    return run


def test_the_table_prints_path_turn_scale_and_ate_per_scene(tmp_path):
    rows = json.loads((_run_folder(tmp_path) / "summary.json").read_text())["scenes"]
    lines = format_summary_table(rows).splitlines()
    assert lines[0].split()[:6] == ["scene", "path", "m", "turn", "deg", "length"]
    scaled = lines[3].split()
    assert scaled[0] == "01_robotcar_like_0"
    assert scaled[1:4] == ["19.0", "90", "0.80"]  # 19 m driven, a right angle, 80 % of it
    assert scaled[6:8] == ["-", "-"]  # shorter than 100 m: no KITTI t_err / r_err


def test_add_copies_the_run_and_render_makes_the_table_and_summary_png(tmp_path, capsys):
    run = _run_folder(tmp_path)
    root = tmp_path / "repo"
    root.mkdir()
    (root / "README.md").write_text(
        "<!-- results:main:scenes begin -->\n<!-- results:main:scenes end -->\n"
    )
    assert main(["results", "add", str(run), "main", "--root", str(root)]) == 0
    results = root / "docs" / "results" / "main"
    assert (results / "scenes" / "01_robotcar_like_0" / "ground_truth.txt").is_file()
    assert (results / "summary.png").stat().st_size > 0
    assert main(["results", "render", "--check", "--root", str(root)]) == 1
    assert main(["results", "render", "--root", str(root), "--figures"]) == 0
    text = (root / "README.md").read_text()
    assert "| 01_robotcar_like_0 | 19.0 | 90 | 0.80 |" in text
    assert "One run." in text
    assert (
        "from `docs/results/main/summary.json`; data produced by `python train.py` at commit "
        "`fedcba987654` in 10.0 min._"
    ) in text
    assert main(["results", "render", "--check", "--root", str(root)]) == 0


def test_add_refuses_a_folder_without_results(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["results", "add", str(tmp_path / "empty"), "x", "--root", str(tmp_path)]) == 1
    assert "neither protocol.json nor summary.json" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["../../escape", "/tmp/absolute", "a/b", ".", "..", ".hidden"])
def test_add_refuses_a_name_that_is_not_a_plain_folder_name(tmp_path, capsys, name):
    run = _run_folder(tmp_path)
    root = tmp_path / "repo"
    assert main(["results", "add", str(run), name, "--root", str(root)]) == 1
    assert "a plain folder name" in capsys.readouterr().err
    assert not root.exists() and not (tmp_path / "escape").exists()


def test_add_refuses_an_incomplete_run_and_leaves_the_results_as_they_were(tmp_path, capsys):
    run = _run_folder(tmp_path)
    root = tmp_path / "repo"
    assert main(["results", "add", str(run), "main", "--root", str(root)]) == 0
    results = root / "docs" / "results"
    before = {p: p.read_bytes() for p in results.rglob("*") if p.is_file()}
    # a scene folder the summary lists is missing
    shutil.move(run / "scenes" / "01_robotcar_like_0", tmp_path / "moved")
    assert main(["results", "add", str(run), "main", "--root", str(root)]) == 1
    assert "lists scene 01_robotcar_like_0, but" in capsys.readouterr().err
    shutil.move(tmp_path / "moved", run / "scenes" / "01_robotcar_like_0")
    # the run's saved progress has a scene the summary does not list (killed in between)
    (run / "state").mkdir()
    (run / "state" / "progress.json").write_text(
        json.dumps(
            {
                "completed_scenes": ["00_kitti_like_0", "01_robotcar_like_0", "02_x"],
                "logger_step": 3,
            }
        )
    )
    assert main(["results", "add", str(run), "main", "--root", str(root)]) == 1
    assert "the summary does not match the run" in capsys.readouterr().err
    after = {p: p.read_bytes() for p in results.rglob("*") if p.is_file()}
    assert after == before and sorted(p.name for p in results.iterdir()) == ["main"]


def test_add_replaces_the_folder_whole(tmp_path):
    run = _run_folder(tmp_path)
    root = tmp_path / "repo"
    stale = root / "docs" / "results" / "main" / "scenes" / "99_old" / "trajectory.txt"
    stale.parent.mkdir(parents=True)
    stale.write_text("from an earlier run")
    assert main(["results", "add", str(run), "main", "--root", str(root)]) == 0
    assert not stale.parent.exists()
    assert sorted(p.name for p in (root / "docs" / "results").iterdir()) == ["main"]
    assert (root / "docs" / "results" / "main" / "summary.png").is_file()


def test_a_slam_run_adds_the_odometry_ate_and_the_loop_counts():
    from continual_slam.evaluation.run_summary import run_summary_table

    row = {"scene": "00_loop", "ate_m": 2.0, "ate_m_odometry": 5.0, "loops_accepted": 3}
    row["loops_rejected"] = 1
    table = run_summary_table([row])
    assert table.columns[-3:] == ["ATE odometry only (m)", "Loops accepted", "Loops rejected"]
    assert "| 5.00 | 3 | 1 |" in table.to_markdown()
    assert "Loops accepted" not in run_summary_table([{"scene": "x", "ate_m": 1.0}]).columns


def test_depth_and_map_quality_columns_appear_where_a_scene_has_them():
    from continual_slam.evaluation.run_summary import run_summary_table

    row = {"scene": "00_loop", "ate_m": 2.0, "depth_abs_rel": 0.125, "map_fscore_50cm": 0.5}
    row |= {"depth_median_scaled_abs_rel": 0.1, "map_odometry_fscore_50cm": 0.25}
    row |= {"map_accuracy_mean_m": 0.3}
    table = run_summary_table([row])
    assert table.columns[-5:] == [
        "Depth abs rel",
        "Depth abs rel, median-scaled",
        "Map F@0.5 m",
        "Map F@0.5 m, odometry only",
        "Map accuracy (m)",
    ]
    assert "| 0.125 | 0.100 | 0.50 | 0.25 | 0.30 |" in table.to_markdown()
    printed = format_summary_table([row]).splitlines()
    assert printed[0].rstrip().endswith("abs rel F@0.5m") and printed[2].split()[-2:] == [
        "0.125",
        "0.50",
    ]
    assert "abs rel" not in format_summary_table([{"scene": "x", "ate_m": 1.0}])
