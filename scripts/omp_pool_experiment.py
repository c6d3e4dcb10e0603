"""Why the live session runs its loop on the caller's thread: an idle OpenMP pool elsewhere.

    python scripts/omp_pool_experiment.py [--frames 4]

Times the batch job's own per-scene loop (dual, 96x320, c = 5, the batch path of
scripts/benchmark_session.py) three ways in one process: alone; while another thread that once
ran a parallel torch operation (and so owns a libgomp thread pool) waits; and after that thread
has ended. With more libgomp-managed threads than CPUs, libgomp throttles the spinning of the
working pool's threads between parallel regions, and the loop slows down.
"""

from __future__ import annotations

import argparse
import statistics
import threading

import torch
from benchmark_session import _batch_seconds

from continual_slam.data.toy import ToyScene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=4, help="timed adapted frames per run")
    args = parser.parse_args()
    run_args = argparse.Namespace(
        strategy="dual", cycles=5, warmup=2, frames=args.frames, height=96, width=320
    )
    scene = ToyScene(num_frames=4 + args.frames, height=96, width=320, seed=0)

    def seconds_per_frame() -> float:
        return statistics.median(_batch_seconds(run_args, scene))

    print(f"alone: {seconds_per_frame():.3f} s/frame")
    release = threading.Event()

    def idle_pool() -> None:
        x = torch.randn(2000, 2000)
        (x @ x).sum()  # a parallel region: this thread now owns a pool of helper threads
        release.wait()

    other = threading.Thread(target=idle_pool)
    other.start()
    print(f"with an idle pool in another thread: {seconds_per_frame():.3f} s/frame")
    release.set()
    other.join()
    print(f"after that thread ended: {seconds_per_frame():.3f} s/frame")
    print(f"{torch.get_num_threads()} intra-op threads")


if __name__ == "__main__":
    main()
