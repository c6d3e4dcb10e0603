"""The live session's per-step overhead over the batch job's step, on the same toy frames.

    python scripts/benchmark_session.py --strategy dual --height 96 --width 320 --cycles 5 \
        --frames 8 --warmup 2 --repeats 2 [--viewer [--client socket|browser]] [--json] \
        [--table DIR]

The batch job's time per adapted frame is the interval between the ends of consecutive
training steps inside its Trainer (the step, Lightning's work around it and reading the next
frame); the session's is the wall time of `ContinualSLAM.step()` on the same frame handed over
as uint8 RGB (conversion to the networks' tensor, the same per-frame step called directly, the
result). Both start
from the same seeded weights; the runs alternate (batch, session, batch, ...) in this process,
so a change of the machine's load hits both alike. Prints the medians over the timed adapted
frames, their ratio and the load average; `--table DIR` also writes DIR/table.json for the docs
(`cslam results render`). What the runs print goes to stderr.

`--viewer` adds a third path, the session with the live viewer on (`viewer.live.LiveViewer`,
what `viewer.enabled=true` builds), and its overhead over the plain session, with no page open
or with a client connected throughout: `--client socket` receives every message the viewer
sends, as a browser on another machine (the server's whole cost, no rendering here); `--client
browser` is a headless Chromium (`scripts/browser.py`) on this machine, whose software WebGL
rendering shares the step's cores.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from benchmarking import AdaptedFrameIntervals, timing_trainer

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.buffers import UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.deploy.session import ContinualSLAM
from continual_slam.deploy.stream import Deployment, adapt_scene
from continual_slam.evaluation.table_result import script_command, write_table_result
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.slam import OdometryBackend


def _deployment(args: argparse.Namespace, trainer=None) -> Deployment:
    L.seed_everything(0, workers=True, verbose=False)
    cls = STRATEGIES.get(args.strategy)
    strategy = cls(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4, foreach=True),
        buffer=UnboundedBuffer(seed=0) if cls.uses_replay else None,
    )
    return Deployment(
        strategy,
        SelfSupervisedLoss(automask=False),
        OdometryBackend(),
        AdaptationOptions(update_cycles=args.cycles),
        trainer=trainer,
    )


def _batch_seconds(args: argparse.Namespace, scene: ToyScene) -> list[float]:
    timer = AdaptedFrameIntervals()
    adapt_scene(_deployment(args, timing_trainer(timer)), scene)
    return timer.seconds[args.warmup :]


def _session_seconds(
    args: argparse.Namespace, scene: ToyScene, run_dir: Path, viewer: bool = False
) -> list[float]:
    deployment = _deployment(args)
    if not viewer:
        return _stepped_session(args, scene, run_dir, deployment)
    from continual_slam.viewer.live import LiveViewer

    deployment.viewer = LiveViewer(port=0)
    if args.client == "none":
        return _stepped_session(args, scene, run_dir, deployment)
    with _client(args.client, deployment.viewer):
        return _stepped_session(args, scene, run_dir, deployment)


@contextlib.contextmanager
def _client(kind: str, viewer):
    """A page on `viewer` (a LiveViewer) while the block runs: a headless Chromium, or a
    websocket that receives (and drops) every message."""
    url = viewer.url
    if kind == "browser":
        from browser import chromium_page

        with chromium_page(url):
            deadline = time.monotonic() + 60
            while not viewer.server.get_clients():  # the page has loaded and reported in
                if time.monotonic() > deadline:
                    raise TimeoutError("Chromium did not connect to the viewer within 60 s")
                time.sleep(0.1)
            yield
        return
    import viser
    from websockets.sync.client import connect

    socket = connect(url.replace("http://", "ws://"), subprotocols=[f"viser-v{viser.__version__}"])
    stop = threading.Event()

    def receive() -> None:
        while not stop.is_set():
            try:
                socket.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # the server stopped
                return

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        socket.close()


def _stepped_session(
    args: argparse.Namespace, scene: ToyScene, run_dir: Path, deployment: Deployment
) -> list[float]:
    session = ContinualSLAM(deployment, run_dir)
    session.start_scene(scene.environment, np.asarray(scene.K), (args.height, args.width))
    seconds = []
    for index in range(len(scene)):
        frame = scene[index]
        image = (frame.image.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        result = session.step(image, frame.timestamp_s, frame.speed_mps)
        if result.adapted:
            seconds.append(result.seconds)
    session.close()
    return seconds[args.warmup :]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="dual")
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--cycles", type=int, default=5)
    parser.add_argument("--frames", type=int, default=8, help="timed adapted frames per run")
    parser.add_argument("--warmup", type=int, default=2, help="adapted frames not timed")
    parser.add_argument("--repeats", type=int, default=2, help="alternating runs of each")
    parser.add_argument("--viewer", action="store_true", help="also the session with the viewer")
    parser.add_argument(
        "--client", choices=["none", "socket", "browser"], default="none", help="on the viewer"
    )
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--table", type=Path, help="also write DIR/table.json for the docs")
    args = parser.parse_args()
    started = time.perf_counter()
    # the batch path reads the toy frames as floats, the session gets them as 8-bit RGB: the
    # same work per step (this compares times, not results; tests/deploy/test_session.py does)
    scene = ToyScene(
        num_frames=2 + args.warmup + args.frames, height=args.height, width=args.width, seed=0
    )
    batch, session, viewed = [], [], []
    with (
        tempfile.TemporaryDirectory(prefix="cslam-session-bench-") as tmp,
        contextlib.redirect_stdout(sys.stderr),
    ):
        for repeat in range(args.repeats):
            batch += _batch_seconds(args, scene)
            session += _session_seconds(args, scene, Path(tmp) / f"run_{repeat}")
            if args.viewer:
                viewed += _session_seconds(args, scene, Path(tmp) / f"viewed_{repeat}", True)
    report = {
        "strategy": args.strategy,
        "height": args.height,
        "width": args.width,
        "cycles": args.cycles,
        "timed_frames": len(batch),
        "threads": torch.get_num_threads(),
        "batch_seconds_per_frame": statistics.median(batch),
        "session_seconds_per_frame": statistics.median(session),
        "overhead": statistics.median(session) / statistics.median(batch) - 1,
        **(
            {
                "viewer_client": args.client,
                "viewer_seconds_per_frame": statistics.median(viewed),
                "viewer_overhead": statistics.median(viewed) / statistics.median(session) - 1,
            }
            if viewed
            else {}
        ),
        "load_average": os.getloadavg(),
    }
    if args.table is not None:
        command = script_command(__file__)
        write_table_result(args.table, _table(report), command, started)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(
        f"{args.strategy} {args.height}x{args.width} c={args.cycles}: batch "
        f"{report['batch_seconds_per_frame']:.3f} s/frame, session "
        f"{report['session_seconds_per_frame']:.3f} s/frame, overhead "
        f"{100 * report['overhead']:+.1f} % over {len(batch)} frames each "
        f"(load {report['load_average'][0]:.2f})"
    )
    if viewed:
        print(
            f"with the live viewer (client: {args.client}): "
            f"{report['viewer_seconds_per_frame']:.3f} s/frame, "
            f"{100 * report['viewer_overhead']:+.1f} % over the session"
        )


def _table(report: dict) -> dict:
    """The report as a table.json table: seconds per adapted frame of each path."""
    rows = [
        [
            "batch job (the Trainer's loop of train.py)",
            report["batch_seconds_per_frame"],
            report["timed_frames"],
        ],
        [
            "live session (ContinualSLAM.step())",
            report["session_seconds_per_frame"],
            report["timed_frames"],
        ],
    ]
    if "viewer_overhead" in report:
        rows.append(_viewer_row(report))
    return {
        "title": "Live session against the batch job: seconds per adapted frame",
        "columns": ["Path", "s/frame (median)", "Frames timed"],
        "rows": rows,
        "formats": {"1": ".3f", "2": "d"},
        "notes": [
            f"Session overhead {100 * report['overhead']:+.1f} %. One sitting, the paths "
            f"alternating in one process: {report['strategy']}, "
            f"{report['height']}x{report['width']}, c = {report['cycles']}, "
            f"{report['threads']} threads, load average {report['load_average'][0]:.2f} at the end."
        ],
    }


def _viewer_row(report: dict) -> list:
    client = {
        "none": "no page open",
        "socket": "a client receiving every message",
        "browser": "a headless Chromium on the same cores",
    }[report["viewer_client"]]
    return [
        f"live session with the viewer (viewer.enabled=true, {client}; "
        f"{100 * report['viewer_overhead']:+.1f} % over the session)",
        report["viewer_seconds_per_frame"],
        report["timed_frames"],
    ]


if __name__ == "__main__":
    main()
