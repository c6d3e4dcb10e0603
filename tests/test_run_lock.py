"""One writer per run folder: a second process is refused by name, a dead holder never blocks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from continual_slam.run_lock import RunFolderBusy, acquire_run_folder, release_run_folder

REPO = Path(__file__).resolve().parents[1]
HOLD = (
    "import sys; from continual_slam.run_lock import acquire_run_folder; "
    "acquire_run_folder(sys.argv[1]); print('held', flush=True); sys.stdin.read()"
)
TRY = (
    "import sys; from continual_slam.run_lock import RunFolderBusy, acquire_run_folder\n"
    "try:\n    acquire_run_folder(sys.argv[1])\nexcept RunFolderBusy as error:\n"
    "    print(error); sys.exit(3)"
)


def _try_in_another_process(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", TRY, str(folder)], capture_output=True, text=True, timeout=60
    )


def test_a_second_process_is_refused_naming_the_holder_and_a_dead_holder_never_blocks(tmp_path):
    folder = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunFolderBusy, match=rf"{folder} is in use by process {holder.pid} "):
            acquire_run_folder(folder)
    finally:
        holder.kill()  # SIGKILL: no clean-up of its own
        holder.wait(timeout=30)
    acquire_run_folder(folder)  # the OS dropped the dead holder's lock
    release_run_folder(folder)


def test_the_lock_is_reentrant_in_a_process_and_free_after_the_last_release(tmp_path):
    folder = tmp_path / "run"
    acquire_run_folder(folder)
    acquire_run_folder(folder)  # e.g. train.py's Hydra callback, then run_adaptation
    release_run_folder(folder)
    refused = _try_in_another_process(folder)
    assert refused.returncode == 3 and f"in use by process {os.getpid()}" in refused.stdout
    release_run_folder(folder)
    assert _try_in_another_process(folder).returncode == 0


def test_a_distributed_runs_other_ranks_share_the_first_ones_folder(tmp_path):
    folder = tmp_path / "run"
    acquire_run_folder(folder)  # rank 0
    try:
        rank_1 = subprocess.run(
            [sys.executable, "-c", TRY, str(folder)],
            env={**os.environ, "LOCAL_RANK": "1"},
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert rank_1.returncode == 0, rank_1.stdout
    finally:
        release_run_folder(folder)


def test_train_py_on_a_folder_in_use_is_refused_before_hydra_writes_into_it(tmp_path):
    folder = tmp_path / "run"
    acquire_run_folder(folder)
    try:
        done = subprocess.run(
            [
                sys.executable,
                "train.py",
                "experiment=smoke",
                "logger=none",
                f"hydra.run.dir={folder}",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        release_run_folder(folder)
    assert done.returncode != 0
    assert f"{folder} is in use by process {os.getpid()}" in done.stderr
    assert sorted(p.name for p in folder.iterdir()) == [".lock"]  # no .hydra/, no train.log
