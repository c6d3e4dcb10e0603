"""Time the synthetic world: plan and render a scene and write it in the KITTI layout.

    python scripts/benchmark_synthetic.py                       # 500 frames of kitti_like, 96x320
    python scripts/benchmark_synthetic.py --env robotcar_like --frames 200 --height 64 --width 192

Prints the seconds for planning (route, speed profile, city) and for rendering + writing, and
the frame rate. The issue's budget: 500 frames at 96x320 in under a minute on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from continual_slam.synthetic.scene import SyntheticScene
from continual_slam.synthetic.writer import write_kitti_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="kitti_like")
    parser.add_argument("--scene", type=int, default=1)
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=320)
    args = parser.parse_args()

    started = time.perf_counter()
    scene = SyntheticScene(args.env, args.scene, args.frames, args.height, args.width)
    planned = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cslam-bench-") as out:
        write_kitti_scene(scene, out)
    finished = time.perf_counter()
    render_s = finished - planned
    print(
        f"{args.env} scene {args.scene}: {args.frames} frames at {args.height}x{args.width} "
        f"({len(scene.layout.boxes)} boxes, {scene.trajectory.distance_m[-1]:.0f} m driven)"
    )
    print(
        f"  plan {planned - started:.2f} s, render + write {render_s:.2f} s "
        f"({1000 * render_s / args.frames:.1f} ms/frame, {args.frames / render_s:.1f} frames/s), "
        f"total {finished - started:.2f} s on {torch.get_num_threads()} threads"
    )


if __name__ == "__main__":
    main()
