"""An analysis script's table written as a committed result file, `<folder>/table.json`."""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.provenance import git_revision


def script_command(script_file: str, argv: list[str] | None = None) -> str:
    """`python scripts/<name> <arguments>` for a script's provenance line: `script_file` is the
    script's __file__, `argv` its arguments (default: the command line's)."""
    arguments = sys.argv[1:] if argv is None else argv
    return shlex.join(["python", f"scripts/{Path(script_file).name}", *arguments])


def write_table_result(folder: Path, table: dict, command: str, started_s: float) -> Path:
    """folder/table.json: `table` (title, columns, rows, formats, notes) and where it came from:
    the git commit, `command` and the wall time since `started_s` (a time.perf_counter value).
    `cslam results render` turns it into the docs' `results:<name>:table` blocks."""
    content = {
        **table,
        "git": git_revision(),
        "command": command,
        "wall_seconds": time.perf_counter() - started_s,
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "table.json"
    atomic_write_bytes(path, (json.dumps(content, indent=2) + "\n").encode())
    return path
