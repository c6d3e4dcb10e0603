"""Atomic writes: a failed write (full disk, crash mid-write) leaves the previous file intact."""

import errno
import os

import pytest
import torch

from continual_slam import atomic_io
from continual_slam.run_state import StreamProgress, load_run_state, save_run_state


def _fill_the_disk(monkeypatch):
    def no_space(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic_io.os, "fsync", no_space)


def test_a_full_disk_keeps_the_previous_file_and_says_so(tmp_path, monkeypatch):
    path = tmp_path / "state.bin"
    atomic_io.atomic_write_bytes(path, b"old state")
    _fill_the_disk(monkeypatch)
    with pytest.raises(OSError, match="no space left.*previous state.bin is unchanged") as caught:
        atomic_io.atomic_write_bytes(path, b"new state that does not fit")
    assert caught.value.errno == errno.ENOSPC
    assert path.read_bytes() == b"old state"
    assert os.listdir(tmp_path) == ["state.bin"]  # no temporary file left behind


def test_a_full_disk_during_a_state_save_leaves_the_saved_state_loadable(tmp_path, monkeypatch):
    state = {"weights": torch.arange(4.0)}
    save_run_state(tmp_path, state, StreamProgress(["00_a"], 10))
    _fill_the_disk(monkeypatch)
    with pytest.raises(OSError, match="no space left"):
        save_run_state(tmp_path, {"weights": torch.zeros(4)}, StreamProgress(["00_a", "01_b"], 20))
    monkeypatch.undo()
    strategy_state, progress = load_run_state(tmp_path)
    assert torch.equal(strategy_state["weights"], torch.arange(4.0))
    assert progress.completed_scenes == ["00_a"]


def test_other_errors_pass_through_unchanged(tmp_path, monkeypatch):
    def denied(descriptor):
        raise PermissionError(errno.EACCES, "denied")

    monkeypatch.setattr(atomic_io.os, "fsync", denied)
    with pytest.raises(PermissionError, match="denied"):
        atomic_io.atomic_write_bytes(tmp_path / "x", b"data")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("keep_bytes", [0, 10, 200])
def test_a_truncated_state_file_gives_a_clear_error_naming_it(tmp_path, keep_bytes):
    save_run_state(tmp_path, {"weights": torch.arange(100.0)}, StreamProgress())
    path = tmp_path / "strategy.pt"
    path.write_bytes(path.read_bytes()[:keep_bytes])
    with pytest.raises(ValueError, match=f"{path}.*truncated or foreign"):
        load_run_state(tmp_path)


def test_a_foreign_state_file_gives_a_clear_error(tmp_path):
    torch.save({"something": "else"}, tmp_path / "strategy.pt")
    with pytest.raises(ValueError, match="not a continual_slam state file"):
        load_run_state(tmp_path)
