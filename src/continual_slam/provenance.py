"""Where a result came from: the git revision of the code that produced it."""

from __future__ import annotations

import subprocess
from pathlib import Path


def git_revision(folder: Path | None = None) -> dict:
    """{"commit": HEAD's hash or "unknown", "dirty": uncommitted changes to tracked files (None
    where unknown)} of the repository holding `folder` (this package's source by default)."""
    folder = folder or Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(folder), *args], capture_output=True, text=True, timeout=30
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": "unknown", "dirty": None}
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit.strip(), "dirty": None if status is None else bool(status.strip())}
