"""The package's layers (pyproject.toml, [tool.importlinter]; docs/architecture.md): checked by
import-linter on the source, so a lazy import inside a function counts too."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import continual_slam

PACKAGE = Path(continual_slam.__file__).resolve().parent
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def lint_imports(repo_root: Path, source_root: Path) -> subprocess.CompletedProcess:
    """Run the project's contracts on the package found under `source_root`."""
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(repo_root / "pyproject.toml"), "--no-cache"],
        cwd=repo_root,
        env={**os.environ, "PYTHONPATH": str(source_root)},
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_layer_contract_holds(repo_root):
    result = lint_imports(repo_root, PACKAGE.parent)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "Contracts: 1 kept, 0 broken." in result.stdout


def test_an_upward_import_breaks_the_contract(repo_root, tmp_path):
    """A lazy import of the CLI inside geometry, the lowest layer, is caught and named."""
    copy = tmp_path / "continual_slam"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    with (copy / "geometry" / "transforms.py").open("a") as module:
        module.write("\n\ndef _upward():\n    import continual_slam.cli.train  # noqa: F401\n")
    result = lint_imports(repo_root, tmp_path)
    assert result.returncode != 0, result.stdout[-3000:]
    assert "layers BROKEN" in result.stdout
    assert "continual_slam.geometry.transforms -> continual_slam.cli.train" in result.stdout


def test_the_architecture_page_lists_the_contract_layers(repo_root):
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    contract = tomllib.loads((repo_root / "pyproject.toml").read_text())["tool"]["importlinter"]
    (layers,) = [c["layers"] for c in contract["contracts"] if c["type"] == "layers"]
    page = (repo_root / "docs" / "architecture.md").read_text()
    (block,) = re.findall(r"```layers\n(.*?)```", page, flags=re.S)
    assert block.strip().splitlines() == layers
