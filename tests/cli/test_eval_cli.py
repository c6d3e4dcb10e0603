"""`cslam eval kitti | ate | rpe`: numbers, JSON, and clean failures on malformed files."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from continual_slam.cli.main import main
from continual_slam.evaluation.trajectory_io import format_kitti_poses


def _line(n: int, step_m: float) -> np.ndarray:
    """(n, 4, 4) poses driving straight ahead (z) with a slow sideways drift."""
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = np.arange(n) * step_m
    poses[:, 0, 3] = 0.002 * np.arange(n) ** 1.5
    return poses


@pytest.fixture
def files(tmp_path):
    gt = tmp_path / "gt.txt"
    gt.write_text(format_kitti_poses(_line(301, 1.0)))
    pred = tmp_path / "pred.txt"
    pred.write_text(format_kitti_poses(_line(301, 1.1)))
    return gt, pred


def _json(capsys, argv):
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    return json.loads(captured.out)


def test_kitti_json_has_the_documented_keys_and_numbers(files, capsys):
    gt, pred = files
    result = _json(capsys, ["eval", "kitti", "--gt", str(gt), "--pred", str(pred), "--json"])
    assert result["t_err_percent"] == pytest.approx(10.0, rel=2e-2)
    assert result["r_err_deg_per_100m"] == pytest.approx(0.0, abs=1e-3)
    assert result["segments"] > 0 and result["align"] == "none"
    assert set(result["per_length"]) == {"100", "200"}
    assert result["per_length"]["100"]["t_err_percent"] == pytest.approx(10.0, rel=2e-2)
    assert set(result["per_speed"]) == {"8", "10"}  # about 9.9 m/s at 10 Hz
    aligned = _json(
        capsys,
        ["eval", "kitti", "--gt", str(gt), "--pred", str(pred), "--align", "scale", "--json"],
    )
    assert aligned["t_err_percent"] < 0.5 and aligned["align"] == "scale"


def test_kitti_text_output_and_timestamps(files, tmp_path, capsys):
    gt, pred = files
    times = tmp_path / "times.txt"
    times.write_text("".join(f"{0.05 * i:.6e}\n" for i in range(301)))
    assert main(["eval", "kitti", "--gt", str(gt), "--pred", str(pred), "--times", str(times)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("t_err 10.")
    assert "per length:" in out and "per speed:" in out and "20 m/s" in out


def test_kitti_on_a_path_shorter_than_100_m_says_so(tmp_path, capsys):
    short = tmp_path / "short.txt"
    short.write_text(format_kitti_poses(_line(50, 1.0)))
    result = _json(capsys, ["eval", "kitti", "--gt", str(short), "--pred", str(short), "--json"])
    assert result["t_err_percent"] is None and result["segments"] == 0
    assert main(["eval", "kitti", "--gt", str(short), "--pred", str(short)]) == 0
    assert "shorter than 100 m" in capsys.readouterr().out


def test_ate_and_rpe(files, capsys):
    gt, pred = files
    ate = _json(capsys, ["eval", "ate", "--gt", str(gt), "--pred", str(gt), "--json"])
    assert ate["rmse"] == 0.0 and ate["count"] == 301 and ate["unit"] == "m"
    ate = _json(capsys, ["eval", "ate", "--gt", str(gt), "--pred", str(pred), "--json"])
    assert set(ate) >= {"rmse", "mean", "median", "std", "min", "max"}
    assert ate["max"] == pytest.approx(30.0, rel=1e-2)  # 10 % of the 300 m path at the end
    sim3 = _json(
        capsys, ["eval", "ate", "--gt", str(gt), "--pred", str(pred), "--align", "sim3", "--json"]
    )
    assert sim3["rmse"] < 0.1 * ate["rmse"]
    rpe = _json(
        capsys,
        ["eval", "rpe", "--gt", str(gt), "--pred", str(pred), "--delta", "10", "--json"],
    )
    assert rpe["mean"] == pytest.approx(1.0, rel=2e-2) and rpe["count"] == 30
    assert rpe["delta_unit"] == "frames" and rpe["relation"] == "translation"
    assert main(["eval", "ate", "--gt", str(gt), "--pred", str(pred)]) == 0
    assert capsys.readouterr().out.startswith("ATE (m, 301 values, alignment none): rmse ")


def _set_word(text: str, line: int, word: int, value: str) -> str:
    lines = text.split("\n")
    words = lines[line - 1].split()
    words[word] = value
    lines[line - 1] = " ".join(words)
    return "\n".join(lines)


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda text: text.replace("\n", " 7\n", 2), r"pred.txt:1: expected 12 numbers, got 13"),
        (lambda text: _set_word(text, 7, 11, "NaN"), r"pred.txt:7: non-finite value 'NaN'"),
        (lambda text: _set_word(text, 9, 3, "0,5"), r"pred.txt:9: not a number: '0,5'"),
        (lambda text: text + "1 0 0 0 0 1 0 0 0 0 1 3\n", r"pred.txt:302: pose 302 has no "),
        (lambda text: text.split("\n", 5)[5], r"gt.txt:297: pose 297 has no counterpart"),
    ],
    ids=["columns", "nan", "comma", "longer", "shorter"],
)
def test_malformed_files_exit_2_naming_file_and_line(files, capsys, corrupt, message):
    gt, pred = files
    pred.write_text(corrupt(pred.read_text()))
    for metric in ("kitti", "ate", "rpe"):
        assert main(["eval", metric, "--gt", str(gt), "--pred", str(pred)]) == 2
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.startswith(f"cslam eval {metric}: error: ")
        assert len(captured.err.strip().splitlines()) == 1
        assert re.search(message, captured.err), captured.err


def test_missing_files_and_bad_times_exit_2(files, tmp_path, capsys):
    gt, pred = files
    assert main(["eval", "ate", "--gt", str(tmp_path / "nope.txt"), "--pred", str(pred)]) == 2
    assert "nope.txt does not exist" in capsys.readouterr().err
    times = tmp_path / "times.txt"
    times.write_text("0.0\n0.1\n")
    argv = ["eval", "kitti", "--gt", str(gt), "--pred", str(pred), "--times", str(times)]
    assert main(argv) == 2
    assert f"{times}:2: the last of 2 timestamps" in capsys.readouterr().err
    argv = ["eval", "rpe", "--gt", str(gt), "--pred", str(pred), "--delta", "2.5"]
    assert main(argv) == 2
    assert "whole number of frames" in capsys.readouterr().err


def test_console_script_reports_malformed_files_without_traceback(files):
    gt, pred = files
    pred.write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    cslam = Path(sys.executable).with_name("cslam")
    executable = str(cslam) if cslam.exists() else shutil.which("cslam")
    assert executable, "the cslam console script is not installed"
    result = subprocess.run(
        [executable, "eval", "kitti", "--gt", str(gt), "--pred", str(pred), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr == f"cslam eval kitti: error: {pred}:1: expected 12 numbers, got 11\n"
