"""The documentation site (mkdocs.yml): `mkdocs build --strict` passes and every page of the
navigation exists."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

MKDOCS = Path(sys.executable).parent / "mkdocs"


def nav_pages(nav: list) -> list[str]:
    """The page files a mkdocs nav names, nested sections included (external links left out)."""
    pages = []
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        if isinstance(value, list):
            pages += nav_pages(value)
        elif "://" not in value:
            pages.append(value)
    return pages


def test_every_page_of_the_nav_exists(repo_root):
    config = yaml.safe_load((repo_root / "mkdocs.yml").read_text())
    docs = repo_root / config.get("docs_dir", "docs")
    pages = nav_pages(config["nav"])
    assert "index.md" in pages
    missing = [page for page in pages if not (docs / page).is_file()]
    assert not missing, f"pages named in mkdocs.yml's nav but not under {docs}: {missing}"


def test_the_site_builds_in_strict_mode(repo_root, tmp_path):
    if not MKDOCS.is_file():
        pytest.skip(f"mkdocs is not installed beside {sys.executable} (pip install -e '.[dev]')")
    site = tmp_path / "site"
    result = subprocess.run(
        [str(MKDOCS), "build", "--strict", "--site-dir", str(site)],
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stdout}{result.stderr}"
    # the API reference is rendered from the docstrings, not left as `:::` directives
    strategies = (site / "api" / "strategies" / "index.html").read_text()
    assert "DualNetworkStrategy" in strategies and ":::" not in strategies
