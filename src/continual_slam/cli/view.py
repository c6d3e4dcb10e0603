"""`cslam view RUN [--port P] [--scene NAME] [--save FILE]`: a run folder in the browser."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from continual_slam.cli.arguments import positive_int


def add_view_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add the `view` subcommand to the `cslam` parser."""
    parser = subparsers.add_parser(
        "view",
        help="a run folder (or a protocol's) in 3D in the browser",
        description="Serve a finished or running run folder on localhost (viser): per scene the "
        "paths, keyframe frustums, the map and its reference, the loops, and a frame slider. "
        "A protocol folder's runs are picked in the page. With --save, write one scene's "
        "recording (.html: opens in any browser; .viser: viser's player) and exit.",
    )
    parser.add_argument("run", type=Path, help="a run folder, or a folder of run folders")
    parser.add_argument("--host", default="127.0.0.1", help="the address to serve on")
    parser.add_argument(
        "--port", type=positive_int, default=8080, help="(the next free one if taken)"
    )
    parser.add_argument("--scene", help="the scene folder's name to show first")
    parser.add_argument("--save", type=Path, metavar="FILE", help="write a recording and exit")
    parser.set_defaults(handler=run_view_command)


def run_view_command(args: argparse.Namespace) -> int:
    """Handler of `cslam view`; returns the exit status (a folder with no run in it is a
    one-line error, `continual_slam.cli.errors`)."""
    import viser

    from continual_slam.viewer.app import RunViewer, save_recording
    from continual_slam.viewer.run_folder import find_runs

    find_runs(args.run)  # refuse a folder without runs before starting a server
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    viewer = RunViewer(server, args.run, scene=args.scene)
    try:
        if args.save is not None:
            if viewer.view is None:
                raise SystemExit(f"error: {args.run}: the scene has no trajectory yet")
            print(f"wrote {save_recording(server, viewer.view, args.save)}")
            return 0
        print(f"viewing {args.run} on http://{args.host}:{server.get_port()} (Ctrl-C stops)")
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 0
    finally:
        viewer.close()
        server.stop()
