"""Atomic file writes: readers see the old content or the new, never a mix or a torn file;
and the one safe reader of the torch files written so (`load_torch_file`)."""

from __future__ import annotations

import errno
import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import torch

from continual_slam.errors import InputFileError, MissingFileError


@contextmanager
def _atomic_file(path: Path) -> Iterator[BinaryIO]:
    """A temporary file in `path`'s folder to write; when the block ends it is fsynced and
    renamed over `path` (on an error it is removed, and a full disk named)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp", dir=path.parent
    )
    try:
        with os.fdopen(descriptor, "wb") as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, 0o644)  # mkstemp creates 0600; saved state is ordinary user data
        os.replace(temporary, path)
    except BaseException as error:
        Path(temporary).unlink(missing_ok=True)
        if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT):
            kept = f"the previous {path.name} is unchanged" if path.exists() else "nothing written"
            raise OSError(
                error.errno, f"no space left on the device writing {path}: {kept}"
            ) from error
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, fsync it, then rename it over `path`."""
    with _atomic_file(Path(path)) as file:
        file.write(data)


#: atomic_write_bytes' temporary files: ".<name>.<mkstemp's 8 characters>.tmp"
TEMPORARY_NAME = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp")


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files that writes killed half-way left below `folder`; returns them.
    Only for a folder no other process writes to (its holder of continual_slam.run_lock)."""
    stale = [
        path
        for path in Path(folder).rglob(".*.tmp")
        if path.is_file() and TEMPORARY_NAME.fullmatch(path.name)
    ]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def atomic_torch_save(path: str | Path, obj: Any) -> None:
    """torch.save, atomically (see `atomic_write_bytes`), streamed into the temporary file: no
    copy of the serialised state in memory (a dual strategy's is about 200 MB)."""
    with _atomic_file(Path(path)) as file:
        torch.save(obj, file)


def load_torch_file(path: str | Path, what: str) -> Any:
    """The tensors and plain values saved in `path`, on the CPU, read with weights_only (no
    pickled code runs). `what` names the file's role in the errors: MissingFileError when it is
    not there, InputFileError naming the file and torch's reason when it cannot be read
    (truncated, foreign, or pickled objects)."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{what} {path} is missing")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for truncated or foreign files
        raise InputFileError(
            f"{what} {path} cannot be read (truncated or foreign): {torch_load_reason(error)}"
        ) from error


def torch_load_reason(error: Exception) -> str:
    """The line of a torch.load failure that says what is wrong with the file (torch wraps the
    unpickler's reason in a paragraph about the weights_only default)."""
    text = str(error)
    marker = "WeightsUnpickler error:"
    if marker in text:
        text = text.split(marker, 1)[1]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__
