"""`cslam live --video PATH | --camera N [overrides]`: the live session on a stream of frames."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from continual_slam.cli.arguments import positive_float, positive_int
from continual_slam.cli.errors import report_error


def add_live_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add the `live` subcommand to the `cslam` parser."""
    parser = subparsers.add_parser(
        "live",
        help="continual SLAM on a video file or a camera, frame by frame",
        description="Run the session of `python train.py <overrides>`'s config on the frames of "
        "a video or a camera as one scene, with a status line; writes train.py's run folder.",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--video", type=Path, metavar="PATH", help="a video file")
    source.add_argument("--camera", type=int, metavar="N", help="an OpenCV camera index")
    parser.add_argument(
        "--intrinsics",
        type=Path,
        required=True,
        metavar="K.yaml",
        help="fx, fy, cx, cy at the frames' size (as dataset=folder)",
    )
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument(
        "--speed-csv",
        type=Path,
        metavar="CSV",
        help="timestamp_s,speed_mps rows on the frames' clock",
    )
    speed.add_argument("--speed-mps", type=positive_float, help="a constant speed")
    parser.add_argument(
        "--poses",
        type=Path,
        metavar="POSES.txt",
        help="ground truth of a video's frames (KITTI), for the metrics",
    )
    parser.add_argument("--height", type=positive_int, default=192, help="the networks' input")
    parser.add_argument("--width", type=positive_int, default=640)
    parser.add_argument("--environment", default="own_camera", help="the domain label")
    parser.add_argument("--name", help="the scene's name (default live_NN)")
    parser.add_argument("--out", type=Path, help="run folder (default outputs/live/<time>)")
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="draw the scene in the browser as it runs (viewer.enabled=true; viewer.port=P)",
    )
    parser.add_argument("overrides", nargs="*", help="train.py overrides, e.g. strategy=expert")
    parser.set_defaults(handler=run_live_command)


def run_live_command(args: argparse.Namespace) -> int:
    """Handler of `cslam live`; returns the exit status. The video or camera, the intrinsics,
    the speed file and the poses are read and checked before the session is built (and before
    any pre-training); a mistake in them is a one-line error (`continual_slam.cli.errors`)."""
    from continual_slam.deploy.live import (
        camera_frames,
        checked_frames,
        run_live,
        speed_reader,
        speed_source,
        video_frames,
    )
    from continual_slam.evaluation.trajectory_io import read_kitti_poses

    out = args.out or Path("outputs/live") / time.strftime("%Y-%m-%d/%H-%M-%S")
    try:
        source = video_frames(args.video) if args.video else camera_frames(args.camera)
        frames = checked_frames(source, args.intrinsics)
        speed_at = speed_reader(args.speed_csv, args.speed_mps)
        ground_truth = None if args.poses is None else read_kitti_poses(args.poses)
    except (OSError, TimeoutError) as error:  # a camera or file the system cannot open
        return report_error(error)
    from continual_slam.deploy.session import ContinualSLAM

    overrides = [*args.overrides, *(["viewer.enabled=true"] if args.viewer else [])]
    session = ContinualSLAM.from_config(overrides, output_dir=out)
    try:
        metrics = run_live(
            session,
            frames,
            args.intrinsics,
            (args.height, args.width),
            speed_at,
            environment=args.environment,
            name=args.name,
            ground_truth_T_world_cam=ground_truth,
            on_step=lambda result, status: print(f"\r{status.line()}", end="", flush=True),
            speed_description=speed_source(args.speed_csv, args.speed_mps),
        )
    except TimeoutError as error:  # the camera stopped delivering
        print()  # after the status line
        return report_error(error)
    finally:
        session.close()
    ate = metrics.get("ate_m")
    print(f"\nwrote {out}" + ("" if ate is None else f" (ATE {ate:.3f} m)"))
    return 0
