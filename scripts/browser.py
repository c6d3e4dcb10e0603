"""Headless Chromium driven over the DevTools protocol (the viewer's browser test, its docs
screenshot, and `benchmark_session.py --browser`): a page open in a real browser, a screenshot
of it."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
from websockets.sync.client import connect

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def find_chromium() -> str | None:
    return next((path for name in CHROMIUM_NAMES if (path := shutil.which(name))), None)


@contextmanager
def chromium_page(url: str, size: tuple[int, int] = (1200, 800)) -> Iterator[object]:
    """`url` open in headless Chromium (software WebGL); yields the page's DevTools socket."""
    with tempfile.TemporaryDirectory(prefix="cslam-chromium-") as profile:
        process = subprocess.Popen(
            [
                find_chromium(),
                "--headless=new",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--remote-debugging-port=0",
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            port = _devtools_port(Path(profile) / "DevToolsActivePort")
            pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
            page = next(p for p in pages if p["type"] == "page")
            with connect(page["webSocketDebuggerUrl"], max_size=None) as socket:
                call(socket, "Page.navigate", {"url": url})
                yield socket
        finally:
            process.kill()
            process.wait()


def screenshot(url: str, wait_s: float = 10.0, size: tuple[int, int] = (1200, 800)) -> np.ndarray:
    """(H, W, 3) uint8 RGB of `url` in headless Chromium after `wait_s`."""
    with chromium_page(url, size) as socket:
        time.sleep(wait_s)
        result = call(socket, "Page.captureScreenshot", {"format": "png"})
    png = np.frombuffer(base64.b64decode(result["data"]), np.uint8)
    return cv2.cvtColor(cv2.imdecode(png, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def call(socket, method: str, params: dict) -> dict:
    """One DevTools call; its result."""
    call_id = int(time.monotonic_ns() % 1_000_000_000)
    socket.send(json.dumps({"id": call_id, "method": method, "params": params}))
    while True:
        message = json.loads(socket.recv(timeout=60))
        if message.get("id") == call_id:
            if "error" in message:
                raise RuntimeError(f"{method}: {message['error']}")
            return message["result"]


def _devtools_port(path: Path, timeout_s: float = 30.0) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.is_file() and path.read_text().strip():
            return int(path.read_text().split()[0])
        time.sleep(0.1)
    raise TimeoutError(f"Chromium wrote no {path.name} within {timeout_s} s")
