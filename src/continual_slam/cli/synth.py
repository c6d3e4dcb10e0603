"""`cslam synth`: write a synthetic scene in the KITTI odometry layout."""

from __future__ import annotations

import argparse
import sys
import time

from continual_slam.cli.arguments import positive_int, scene_index
from continual_slam.registry import UnknownNameError
from continual_slam.synthetic.environments import get_environment, list_environments
from continual_slam.synthetic.scene import SyntheticScene
from continual_slam.synthetic.writer import write_kitti_scene


def add_synth_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add the `synth` subcommand to the `cslam` parser."""
    names = ", ".join(name for name, _ in list_environments())
    parser = subparsers.add_parser(
        "synth",
        help="render a synthetic scene in the KITTI odometry layout",
        description="Render scene K of a synthetic environment into DIR/sequences/KK (images, "
        "depth, calib.txt, times.txt, speed.txt) and DIR/poses/KK.txt. An identical scene "
        "already in DIR is reused.",
    )
    parser.add_argument(
        "--env",
        required=True,
        metavar="NAME",
        help=f"environment: {names}, or the path of an environment YAML file",
    )
    parser.add_argument(
        "--scene",
        required=True,
        type=scene_index,
        metavar="K",
        help="scene index (0..99); even scenes drive a loop",
    )
    parser.add_argument(
        "--frames", required=True, type=positive_int, metavar="N", help="number of frames"
    )
    parser.add_argument(
        "--height",
        type=positive_int,
        metavar="H",
        help="image height (default: the environment's camera)",
    )
    parser.add_argument(
        "--width",
        type=positive_int,
        metavar="W",
        help="image width (default: the environment's camera)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="KITTI root to write into")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a sequence folder not written by this generator",
    )
    parser.set_defaults(handler=run_synth)


def run_synth(args: argparse.Namespace) -> int:
    """Handler of `cslam synth`; returns the exit status."""
    try:
        env = get_environment(args.env)
        scene = SyntheticScene(env, args.scene, args.frames, args.height, args.width)
        started = time.perf_counter()

        def progress(done: int, total: int) -> None:
            if done % 50 == 0 or done == total:
                print(f"\r  rendered {done}/{total} frames", end="", file=sys.stderr, flush=True)

        sequence_dir, written = write_kitti_scene(scene, args.out, args.overwrite, progress)
    except (UnknownNameError, ValueError, OSError) as error:
        print(f"cslam synth: error: {error}", file=sys.stderr)
        return 2
    if written:
        print(file=sys.stderr)
        elapsed = time.perf_counter() - started
        print(
            f"wrote {scene.name} ({len(scene)} frames, {scene.height}x{scene.width}) to "
            f"{sequence_dir} in {elapsed:.1f} s"
        )
    else:
        print(f"{sequence_dir} already holds {scene.name} with these parameters; reused")
    return 0
