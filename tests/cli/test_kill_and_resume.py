"""SIGKILL `python train.py` at several points and resume it: the end state is bit-identical."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tests.testing.state import assert_same_state

from continual_slam.run_state import SCENE_CHECKPOINT_FILE, load_run_state


def _scene(seed: int) -> str:
    return (
        "{_target_:continual_slam.data.toy.ToyScene,num_frames:10,height:32,width:64,"
        f"seed:{seed},environment:env{seed}}}"
    )


def _command(run_dir: Path) -> list[str]:
    return [
        sys.executable,
        "train.py",
        "stream=single",
        "dataset=toy",
        "strategy=dual",  # with EWC on the generalizer: a combination's add-on state resumes too
        "+addon@strategy.addons.generalizer.ewc=ewc",
        "logger=none",
        f"stream.scenes=[{_scene(0)},{_scene(1)}]",
        "adaptation.update_cycles=2",
        "adaptation.checkpoint_every_frames=2",
        "trainer.enable_progress_bar=false",
        f"hydra.run.dir={run_dir}",
    ]


ENV = {**os.environ, "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "1"}


def _completed_scenes(state_dir: Path) -> int:
    """Scenes the saved state has finished (0 before any state is saved)."""
    try:
        text = (state_dir / "progress.json").read_text()
    except FileNotFoundError:
        return 0
    return len(json.loads(text)["completed_scenes"])


def _checkpoint_inode(state_dir: Path) -> int | None:
    try:
        return (state_dir / SCENE_CHECKPOINT_FILE).stat().st_ino
    except OSError:
        return None


def _run_and_kill(
    repo_root: Path, run_dir: Path, completed: int, checkpoints: int, log_path: Path
) -> None:
    """Start the run and SIGKILL it once `completed` scenes are saved and, inside the next
    scene, `checkpoints` new in-scene checkpoints were written (0: at the scene boundary)."""
    state_dir = run_dir / "state"
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            _command(run_dir), cwd=repo_root, env=ENV, stdout=log, stderr=subprocess.STDOUT
        )
    seen: set[int] = set()
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline:
            if process.poll() is not None:
                raise AssertionError(
                    "the run ended before the kill point: " + log_path.read_text()[-3000:]
                )
            if _completed_scenes(state_dir) == completed:
                inode = _checkpoint_inode(state_dir)
                if inode is not None:
                    seen.add(inode)
                if len(seen) >= checkpoints:
                    return
            time.sleep(0.002)
        raise AssertionError("the kill point was never reached")
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()


def _without_wall_times(path: Path) -> list[list[str]]:
    rows = list(csv.reader(path.read_text().splitlines()))
    column = rows[0].index("step_seconds")
    return [row[:column] + row[column + 1 :] for row in rows]


def _finish(repo_root: Path, run_dir: Path) -> str:
    result = subprocess.run(
        _command(run_dir), cwd=repo_root, env=ENV, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-4000:]
    return result.stdout + result.stderr


# About 140 s on the 2-core machine: slow, to keep the default suite under 15 minutes;
# tests/cli/test_adapt_run.py's killed-run test covers resuming in the default suite.
@pytest.mark.slow
def test_a_run_killed_inside_and_between_scenes_resumes_to_the_same_end(repo_root, tmp_path):
    reference = tmp_path / "reference"
    _finish(repo_root, reference)

    killed = tmp_path / "killed"
    logs = [tmp_path / f"run{i}.log" for i in range(3)]
    _run_and_kill(repo_root, killed, completed=0, checkpoints=2, log_path=logs[0])  # in scene 1
    assert (killed / "state" / SCENE_CHECKPOINT_FILE).is_file()
    _run_and_kill(repo_root, killed, completed=1, checkpoints=0, log_path=logs[1])  # between
    _run_and_kill(repo_root, killed, completed=1, checkpoints=1, log_path=logs[2])  # in scene 2
    last_log = _finish(repo_root, killed)
    # the runs after an in-scene kill continued inside the scene instead of starting it again
    assert "resuming scene 00_env0_toy_00 at frame" in logs[1].read_text()
    assert "resuming scene 01_env1_toy_01 at frame" in last_log

    reference_state, reference_progress = load_run_state(reference / "state")
    killed_state, killed_progress = load_run_state(killed / "state")
    assert killed_progress == reference_progress
    assert_same_state(reference_state, killed_state)
    assert not (killed / "state" / SCENE_CHECKPOINT_FILE).exists()
    for scene in ("00_env0_toy_00", "01_env1_toy_01"):
        for name in ("trajectory.txt", "frame_indices.txt"):
            assert (killed / "scenes" / scene / name).read_bytes() == (
                reference / "scenes" / scene / name
            ).read_bytes(), f"{scene}/{name}"
        # frames.csv too, the wall time of each step aside
        frames = [
            _without_wall_times(run / "scenes" / scene / "frames.csv")
            for run in (reference, killed)
        ]
        assert frames[0] == frames[1], scene
