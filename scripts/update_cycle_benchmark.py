"""Time one update cycle alone: the decoders and the loss, forward and backward, encoders cached.

    python scripts/update_cycle_benchmark.py --height 192 --width 640 --batch 2 --repeats 9 \
        [--device cuda] [--json]

The part of the online step that the fast path cannot share between cycles (docs/performance.md):
randomly initialised DepthNet and PoseNet with frozen encoders whose features are
computed once, random images, and per cycle `forward_triplet` with those features (the loss at
every scale, identity errors reused) and its backward. A batch of 2 is the generalizer's online
plus replay sample, 1 the expert's. The decoders' own forward and backward (a plain sum of their
outputs instead of the loss) are timed alternately with the cycles, so that the loss's share is
the difference of two medians taken over the same stretch of time. Two trees compare by running
this once per tree, e.g. ``PYTHONPATH=<other checkout>/src python scripts/...``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from continual_slam.data.types import Triplet
from continual_slam.learning import TripletFeatures, forward_triplet
from continual_slam.losses import SelfSupervisedLoss, identity_reprojection_errors
from continual_slam.networks import DepthNet, PoseNet


def _frozen_encoders(depth_net: DepthNet, pose_net: PoseNet) -> None:
    for encoder in (depth_net.encoder, pose_net.encoder):
        encoder.eval()
        encoder.requires_grad_(False)


def _toy_triplet(batch: int, height: int, width: int, device: torch.device) -> Triplet:
    generator = torch.Generator().manual_seed(0)
    images = [torch.rand(batch, 3, height, width, generator=generator) for _ in range(3)]
    K = torch.tensor(
        [[0.58 * width, 0.0, 0.5 * width], [0.0, 1.92 * height, 0.5 * height], [0.0, 0.0, 1.0]]
    )
    return Triplet(
        earlier=images[0].to(device),
        target=images[1].to(device),
        later=images[2].to(device),
        K=K.expand(batch, 3, 3).contiguous().to(device),
        distances_m=torch.ones(batch, 2, device=device),
    )


@torch.no_grad()
def _cached_features(depth_net: DepthNet, pose_net: PoseNet, triplet: Triplet) -> TripletFeatures:
    """What the fast path computes once per triplet: the frozen encoders' features and the
    identity reprojection errors."""
    return TripletFeatures(
        depth=depth_net.encode(triplet.target),
        pose_earlier_target=pose_net.encode(triplet.earlier, triplet.target)[-1],
        pose_target_later=pose_net.encode(triplet.target, triplet.later)[-1],
        identity_errors=identity_reprojection_errors(
            triplet.target, [triplet.earlier, triplet.later]
        ),
    )


def _summary(seconds: list[float]) -> dict[str, float]:
    return {"median": statistics.median(seconds), "min": min(seconds), "max": max(seconds)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=192)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--batch", type=int, default=2, help="2: generalizer, 1: expert")
    parser.add_argument("--repeats", type=int, default=9, help="timed cycles (and decoder runs)")
    parser.add_argument("--warmup", type=int, default=2, help="untimed cycles first")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    device = torch.device(args.device)
    torch.manual_seed(0)

    depth_net, pose_net = DepthNet().to(device), PoseNet().to(device)
    _frozen_encoders(depth_net, pose_net)
    loss = SelfSupervisedLoss()
    triplet = _toy_triplet(args.batch, args.height, args.width, device)
    size = (args.height, args.width)
    features = _cached_features(depth_net, pose_net, triplet)
    parameters = [p for p in [*depth_net.parameters(), *pose_net.parameters()] if p.requires_grad]

    def cycle() -> None:
        prediction = forward_triplet(depth_net, pose_net, loss, triplet, features=features)
        prediction.terms.total.backward()

    def decoders() -> None:
        disparities = depth_net.decode(features.depth, size).disparities
        poses = [pose_net.decode([features.pose_earlier_target])]
        poses.append(pose_net.decode([features.pose_target_later]))
        total = sum(d.mean() for d in disparities) + sum(p.translation.sum() for p in poses)
        total.backward()

    def timed(step) -> float:
        for parameter in parameters:
            parameter.grad = None
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        step()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return time.perf_counter() - start

    for _ in range(args.warmup):
        timed(cycle)
        timed(decoders)
    cycle_s, decoders_s = [], []
    for _ in range(args.repeats):
        cycle_s.append(timed(cycle))
        decoders_s.append(timed(decoders))
    report = {
        "height": args.height,
        "width": args.width,
        "batch": args.batch,
        "device": args.device,
        "threads": torch.get_num_threads(),
        "repeats": args.repeats,
        "cycle_s": _summary(cycle_s),
        "decoders_s": _summary(decoders_s),
        "loss_s_median": statistics.median(cycle_s) - statistics.median(decoders_s),
    }
    if args.json:
        print(json.dumps(report))
        return
    print(
        f"{args.height}x{args.width}, batch {args.batch}, {args.device} ({report['threads']} "
        f"threads): cycle {report['cycle_s']['median']:.3f} s (min {report['cycle_s']['min']:.3f}),"
        f" decoders {report['decoders_s']['median']:.3f} s, loss {report['loss_s_median']:.3f} s"
    )


if __name__ == "__main__":
    main()
