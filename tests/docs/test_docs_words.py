"""The docs and the configs speak of the project, not of how it was worked on or of the machine
that wrote them: no issue numbers, no lent or drawn machines, no paths outside the repository
(an example path is spelt /path/to/...), no ../shared."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted(
    [
        ROOT / "README.md",
        *ROOT.glob("docs/**/*.md"),
        *ROOT.glob("conf/**/*.yaml"),
        *ROOT.glob("plugins/*/README.md"),
    ]
)
FORBIDDEN = {
    "an issue number": re.compile(r"\bissues? #?[0-9]", re.IGNORECASE),
    "a lent machine": re.compile(r"\blent\b", re.IGNORECASE),
    "a drawn machine": re.compile(r"\bdrawn\b", re.IGNORECASE),
    "the hand-over folder": re.compile(r"\.\./shared\b"),
    # absolute, not below a placeholder (`<run>/state`, `${x}/y`), not a system path nor a
    # Hydra config group (`override /hydra/sweeper: ...`)
    "a path outside the repository": re.compile(
        r"(?<![\w./:~>})\]*-])/(?!path/to/|dev/|bin/|usr/|etc/|proc/|hydra/)(?:[\w.-]+/)+[\w.-]*"
    ),
}


def _hits(path: Path) -> list[str]:
    found = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        for what, pattern in FORBIDDEN.items():
            match = pattern.search(line)
            if match:
                found.append(f"{path.relative_to(ROOT)}:{number}: {what}: {match[0]!r}")
    return found


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_process_words_or_machine_paths(path):
    assert _hits(path) == []
