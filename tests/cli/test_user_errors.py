"""A user's mistake ends a command with one line and status 2; a fault keeps its traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from continual_slam.cli.errors import USER_ERROR_STATUS, user_errors_reported
from continual_slam.errors import ConfigError


def _train(repo_root, tmp_path, *overrides, full_error=False):
    env = {**os.environ, "HYDRA_FULL_ERROR": "1" if full_error else "0"}
    command = [sys.executable, "train.py", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]
    return subprocess.run(
        command, cwd=repo_root, env=env, capture_output=True, text=True, timeout=120
    )


def test_train_py_refuses_an_unknown_setting_in_one_line_before_any_work(repo_root, tmp_path):
    result = _train(repo_root, tmp_path, "+update_cycles=3")
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == USER_ERROR_STATUS, result.stderr
    assert len(lines) == 1 and lines[0].startswith("error: update_cycles is not a setting")
    assert "adaptation.update_cycles=3" in lines[0] and "Traceback" not in result.stderr
    assert not (tmp_path / "run" / "state").exists()


def test_hydra_full_error_shows_the_traceback_of_a_refusal(repo_root, tmp_path):
    result = _train(repo_root, tmp_path, "+update_cycles=3", full_error=True)
    assert result.returncode != 0 and "Traceback" in result.stderr
    assert "ConfigError: update_cycles is not a setting" in result.stderr


def test_only_user_errors_are_shortened(capsys):
    with pytest.raises(SystemExit) as ended, user_errors_reported():
        raise ConfigError("buffer.capacity must be an integer or null, got 'abc'")
    assert ended.value.code == USER_ERROR_STATUS
    assert (
        capsys.readouterr().err == "error: buffer.capacity must be an integer or null, got 'abc'\n"
    )
    with pytest.raises(ConfigError), user_errors_reported(verbose=True):
        raise ConfigError("shown with its traceback")
    with pytest.raises(RuntimeError), user_errors_reported():
        raise RuntimeError("a fault of the program keeps its traceback")
