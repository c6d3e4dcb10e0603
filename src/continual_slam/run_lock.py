"""One writer per run folder: an OS lock (flock) on `<folder>/.lock`.

A process takes the lock before it reads or writes anything of the folder (train.py through a
Hydra callback, before Hydra writes its .hydra files and train.log; run_adaptation, run_protocol
and the live Session themselves) and keeps it until it is done. A second process on the same
folder is refused at once with RunFolderBusy, naming the folder and the holder's pid. The OS
drops the lock when its holder exits, however it exits, so a lock left by a dead process never
blocks. Within one process the lock is re-entrant (the callback and run_adaptation take the same
folder); the lock file itself stays, empty of meaning once no process holds it. The processes
of a distributed run other than its first (Lightning's DDP re-runs train.py with their rank in
the environment) write into the first one's folder, whose lock covers them: they take none.
"""

from __future__ import annotations

import fcntl
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from continual_slam.errors import UserError

LOCK_FILE = ".lock"

log = logging.getLogger(__name__)


class RunFolderBusy(UserError, RuntimeError):
    """Another process holds the run folder."""


#: set by Lightning (and torchrun) in the processes of a distributed run
RANK_VARIABLES = ("RANK", "LOCAL_RANK", "NODE_RANK")

#: folders this process holds: resolved path -> (lock file descriptor, times taken)
_held: dict[Path, tuple[int, int]] = {}


def acquire_run_folder(folder: str | Path) -> None:
    """Take `folder`'s lock (creating the folder), or raise RunFolderBusy at once; a no-op in
    a distributed run's process other than the first."""
    if _secondary_rank():
        return
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = folder.resolve()
    if key in _held:
        fd, count = _held[key]
        _held[key] = (fd, count + 1)
        return
    path = key / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise RunFolderBusy(
            f"{folder} is in use by process {holder} (it holds {path}): wait for that run to end "
            "or choose another run folder (hydra.run.dir)"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[key] = (fd, 1)


def release_run_folder(folder: str | Path) -> None:
    """Give back one taking of `folder`'s lock (the last one unlocks it); a no-op when this
    process does not hold it."""
    key = Path(folder).resolve()
    if key not in _held:
        return
    fd, count = _held.pop(key)
    if count > 1:
        _held[key] = (fd, count - 1)
        return
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


def _secondary_rank() -> bool:
    return any(os.environ.get(name, "0") not in ("", "0") for name in RANK_VARIABLES)


@contextmanager
def run_folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold `folder`'s lock for the block (acquire_run_folder, release_run_folder)."""
    acquire_run_folder(folder)
    try:
        yield
    finally:
        release_run_folder(folder)


@contextmanager
def waiting_lock(path: str | Path, what: str) -> Iterator[None]:
    """Hold an OS lock on the file `path` for the block, waiting while another process holds
    it (logged once, naming `what` it guards): for work that several runs would otherwise do
    twice at once, e.g. the pre-training of one cache entry. As for run folders, the processes
    of a distributed run other than its first take none."""
    if _secondary_rank():
        yield
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("waiting for %s: another process holds %s", what, path)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases its lock
