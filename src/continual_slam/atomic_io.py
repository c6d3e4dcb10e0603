"""Atomic file writes: readers see the old content or the new, never a mix or a torn file."""

from __future__ import annotations

import errno
import io
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import torch


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, fsync it, then rename it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp", dir=path.parent
    )
    try:
        with os.fdopen(descriptor, "wb") as file:
            file.write(data)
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
    """torch.save, atomically (see `atomic_write_bytes`)."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())
