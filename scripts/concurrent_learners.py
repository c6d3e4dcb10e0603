"""Would dual's two learners gain from running their update cycles concurrently on two cores?

    python scripts/concurrent_learners.py --height 96 --width 320 --cycles 5 --repeats 4 [--json]

One frame's update cycles of `dual` with the encoders' features cached (what the fast path leaves:
decoders, loss, backward, Adam step): the generalizer on a batch of two (online + one replayed
sample), the expert on the online sample, c cycles each, timed three ways in turn, `--repeats`
times: one learner after the other with two intra-op threads per operation (the online step
today); both at once, one Python thread per learner with one intra-op thread each (torch
releases the GIL inside its operations); and one after the other on one thread, which gives the
two-thread efficiency (one-thread time over twice the two-thread time). Random weights and
images; the learners' results do not depend on the mode.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time
from collections.abc import Callable

import torch
from update_cycle_benchmark import _cached_features, _frozen_encoders, _toy_triplet

from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet


def _learner_cycles(batch: int, height: int, width: int, cycles: int) -> Callable[[], None]:
    """A learner with its own networks and Adam; calling the result runs its `cycles` cycles."""
    depth_net, pose_net = DepthNet(), PoseNet()
    _frozen_encoders(depth_net, pose_net)
    loss = SelfSupervisedLoss()
    triplet = _toy_triplet(batch, height, width, torch.device("cpu"))
    features = _cached_features(depth_net, pose_net, triplet)
    parameters = [p for p in [*depth_net.parameters(), *pose_net.parameters()] if p.requires_grad]
    optimizer = torch.optim.Adam(parameters, lr=1e-4)

    def run() -> None:
        for _ in range(cycles):
            prediction = forward_triplet(depth_net, pose_net, loss, triplet, features=features)
            optimizer.zero_grad(set_to_none=True)
            prediction.terms.total.backward()
            optimizer.step()

    return run


def _on_one_thread(run: Callable[[], None]) -> None:
    torch.set_num_threads(1)  # this thread's OpenMP setting (and the default of new threads)
    run()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--cycles", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=4, help="timed rounds of the three modes")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    torch.manual_seed(0)
    threads = torch.get_num_threads()
    generalizer = _learner_cycles(2, args.height, args.width, args.cycles)
    expert = _learner_cycles(1, args.height, args.width, args.cycles)

    def sequential() -> None:
        generalizer()
        expert()

    def concurrent() -> None:
        workers = [
            threading.Thread(target=_on_one_thread, args=(f,)) for f in (generalizer, expert)
        ]
        for worker in workers:
            worker.start()
        for worker in workers:
            worker.join()

    def one_thread() -> None:
        _on_one_thread(sequential)

    modes = {"sequential": sequential, "concurrent": concurrent, "one_thread": one_thread}
    seconds: dict[str, list[float]] = {name: [] for name in modes}
    for round_index in range(args.repeats + 1):  # the first round warms up
        for name, mode in modes.items():
            torch.set_num_threads(threads)
            start = time.perf_counter()
            mode()
            if round_index:
                seconds[name].append(time.perf_counter() - start)
    torch.set_num_threads(threads)
    medians = {name: statistics.median(values) for name, values in seconds.items()}
    report = {
        "height": args.height,
        "width": args.width,
        "cycles": args.cycles,
        "threads": threads,
        "repeats": args.repeats,
        "seconds": seconds,
        "median_s": medians,
        "concurrent_speedup": medians["sequential"] / medians["concurrent"],
        "two_thread_efficiency": medians["one_thread"] / (2 * medians["sequential"]),
    }
    if args.json:
        print(json.dumps(report))
        return
    print(
        f"{args.height}x{args.width}, c = {args.cycles}, {threads} threads: sequential "
        f"{medians['sequential']:.3f} s, concurrent {medians['concurrent']:.3f} s "
        f"({report['concurrent_speedup']:.2f}x), one thread {medians['one_thread']:.3f} s "
        f"(two-thread efficiency {report['two_thread_efficiency']:.2f})"
    )


if __name__ == "__main__":
    main()
