"""A real browser: headless Chromium loads the page `cslam view` serves and a saved recording,
and the screenshots show the drawn scene (slow; skipped without Chromium, the Debian package
`chromium`). With CSLAM_DOCS_SCREENSHOT=1 the served page's screenshot of the committed loop
result is written to docs/images/viewer.png (docs/viewer.md shows it)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from scripts.browser import find_chromium, screenshot

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(find_chromium() is None, reason="no Chromium (apt-get install chromium)"),
]

COMMITTED_RUN = "docs/results/loop_replicate_2"  # slam=gtsam: estimate, odometry, truth


def drawn_pixels(image: np.ndarray) -> int:
    """Pixels of the 3D view's middle that differ from its background (the corner's colour);
    the GUI panel (right) and notices (top left) are left out."""
    height, width = image.shape[:2]
    middle = image[height // 4 : 3 * height // 4, width // 4 : width // 2 + width // 8]
    background = image[height - 80, 10].astype(int)
    return int((np.abs(middle.astype(int) - background).sum(axis=2) > 60).sum())


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def cslam_view(*arguments: str) -> list[str]:
    """The command line of `cslam view COMMITTED_RUN <arguments>`."""
    return [sys.executable, "-m", "continual_slam.cli.main", "view", COMMITTED_RUN, *arguments]


def test_the_served_page_and_a_saved_recording_show_the_scene(repo_root, tmp_path):
    port = free_port()
    process = subprocess.Popen(
        cslam_view("--port", str(port)),
        cwd=repo_root,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while "viewing" not in (line := process.stdout.readline()):
            assert process.poll() is None and time.monotonic() < deadline, line
        served = screenshot(f"http://127.0.0.1:{port}", wait_s=15)
    finally:
        process.terminate()
        process.wait(timeout=30)
    cv2.imwrite(str(tmp_path / "served.png"), served[:, :, ::-1])
    assert drawn_pixels(served) > 2000, tmp_path / "served.png"
    if os.environ.get("CSLAM_DOCS_SCREENSHOT") == "1":
        cv2.imwrite(str(repo_root / "docs/images/viewer.png"), served[:, :, ::-1])

    recording = tmp_path / "loop.html"
    saved = subprocess.run(
        cslam_view("--port", str(free_port()), "--save", str(recording)),
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert saved.returncode == 0, saved.stderr[-2000:]
    replayed = screenshot(recording.as_uri(), wait_s=15)
    cv2.imwrite(str(tmp_path / "recording.png"), replayed[:, :, ::-1])
    assert drawn_pixels(replayed) > 2000, tmp_path / "recording.png"
    assert drawn_pixels(np.full_like(replayed, 255)) == 0
