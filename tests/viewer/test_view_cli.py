"""`cslam view`: a folder without runs is a one-line error; --save writes a recording."""

from __future__ import annotations

from tests.viewer.support import write_run_folder

from continual_slam.cli.main import main


def test_a_folder_without_runs_is_refused(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 2
    assert f"error: {tmp_path}: no run folder" in capsys.readouterr().err


def test_save_writes_a_recording_and_exits(tmp_path, capsys):
    run = write_run_folder(tmp_path / "run")
    out = tmp_path / "recording.html"
    assert main(["view", str(run), "--save", str(out), "--port", "8390"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert out.stat().st_size > 100_000
