"""Is the synthetic domain gap real? Pre-train a little on one environment, compare the losses.

    python scripts/domain_gap_synthetic.py        # cityscapes_like and kitti_like, 200 steps each
    python scripts/domain_gap_synthetic.py --train-envs cityscapes_like robotcar_like --json g.json

DepthNet and PoseNet are trained with the self-supervised loss on keyframe triplets of a few
scenes of each training environment (every environment's networks from the same initial weights),
then evaluated (photometric loss, no gradient) on a held-out scene of every environment. A row
compares environments for one set of networks (the issue's check: higher loss elsewhere than on
its own environment), but image content alone moves the loss too (dark or noisy images score
differently). A column removes that: on environment E, do networks pre-trained on E beat networks
pre-trained elsewhere? The last lines give that ratio (foreign loss / own loss).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
import torch

from continual_slam.data.types import Triplet, collate_triplets
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.synthetic.dataset import SyntheticSceneDataset
from continual_slam.synthetic.environments import list_environments

MIN_DISTANCE_M = 0.2  # as the online loop: a frame is used once the car drove this far


def moving_triplets(dataset: SyntheticSceneDataset) -> list[Triplet]:
    """Triplets of consecutive keyframes, a keyframe being the first frame MIN_DISTANCE_M or
    more past the previous one (the online loop's skip); distances integrate the speeds."""
    speeds, times = dataset.speeds_mps, dataset.times_s
    driven = np.concatenate([[0.0], np.cumsum(0.5 * (speeds[1:] + speeds[:-1]) * np.diff(times))])
    keyframes = [0]
    for index in range(1, len(dataset)):
        if driven[index] - driven[keyframes[-1]] >= MIN_DISTANCE_M:
            keyframes.append(index)
    triplets = []
    for a, b, c in zip(keyframes[:-2], keyframes[1:-1], keyframes[2:], strict=True):
        distances = (float(driven[b] - driven[a]), float(driven[c] - driven[b]))
        triplets.append(Triplet.from_frames(dataset[a], dataset[b], dataset[c], distances))
    return triplets


def evenly(items: list, count: int) -> list:
    if len(items) <= count:
        return items
    return [items[round(i * (len(items) - 1) / (count - 1))] for i in range(count)]


@torch.no_grad()
def photometric_loss(depth_net, pose_net, loss, triplets: list[Triplet], batch: int) -> float:
    depth_net.eval()
    pose_net.eval()
    values = []
    for start in range(0, len(triplets), batch):
        chunk = collate_triplets(triplets[start : start + batch])
        terms = forward_triplet(depth_net, pose_net, loss, chunk).terms
        values.append(terms.photometric.item() * chunk.batch_size)
    return sum(values) / len(triplets)


def pretrain(train: list[Triplet], args: argparse.Namespace, label: str):
    """DepthNet and PoseNet after ``args.steps`` Adam steps on random batches of ``train``."""
    torch.manual_seed(args.seed)  # every environment's model starts from the same weights
    depth_net, pose_net, loss = DepthNet(), PoseNet(), SelfSupervisedLoss()
    optimizer = torch.optim.Adam([*depth_net.parameters(), *pose_net.parameters()], lr=1e-4)
    generator = torch.Generator().manual_seed(args.seed)
    started = time.perf_counter()
    for step in range(1, args.steps + 1):
        depth_net.train()
        pose_net.train()
        picks = torch.randint(len(train), (args.batch,), generator=generator).tolist()
        batch = collate_triplets([train[i] for i in picks])
        terms = forward_triplet(depth_net, pose_net, loss, batch).terms
        optimizer.zero_grad()
        terms.total.backward()
        optimizer.step()
        if step % 50 == 0 or step == args.steps:
            elapsed = time.perf_counter() - started
            print(f"  {label} step {step}: loss {terms.total.item():.4f} ({elapsed:.0f} s)")
    return depth_net, pose_net


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train-envs", nargs="+", default=["cityscapes_like", "kitti_like"])
    parser.add_argument("--train-scenes", type=int, nargs="+", default=[1, 3, 5])
    parser.add_argument("--eval-scene", type=int, default=7)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--height", type=int, default=48)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--eval-triplets", type=int, default=24)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache-dir", default=None, help="default: a temporary folder")
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args()

    cache = args.cache_dir or tempfile.mkdtemp(prefix="cslam-gap-")
    size = dict(num_frames=args.frames, height=args.height, width=args.width, cache_dir=cache)
    names = [name for name, _ in list_environments()]
    evaluation = {
        name: evenly(
            moving_triplets(SyntheticSceneDataset(name, args.eval_scene, **size)),
            args.eval_triplets,
        )
        for name in names
    }
    loss = SelfSupervisedLoss()
    torch.manual_seed(args.seed)
    untrained = DepthNet(), PoseNet()
    losses = {
        "untrained": {
            n: photometric_loss(*untrained, loss, t, args.batch) for n, t in evaluation.items()
        }
    }
    for train_env in args.train_envs:
        train = [
            triplet
            for scene in args.train_scenes
            for triplet in moving_triplets(SyntheticSceneDataset(train_env, scene, **size))
        ]
        print(f"{len(train)} training triplets from {train_env} scenes {args.train_scenes}")
        networks = pretrain(train, args, train_env)
        losses[train_env] = {
            n: photometric_loss(*networks, loss, t, args.batch) for n, t in evaluation.items()
        }

    print(
        f"\nphotometric loss on scene {args.eval_scene} of each environment (columns) of networks "
        f"pre-trained {args.steps} steps on an environment (rows):"
    )
    print(f"  {'':<18}" + "".join(f"{name:>17}" for name in names))
    for row, values in losses.items():
        print(f"  {row:<18}" + "".join(f"{values[name]:>17.4f}" for name in names))
    gaps = {}
    for own in args.train_envs:
        foreign = [env for env in args.train_envs if env != own]
        gaps[own] = {env: losses[env][own] / losses[own][own] for env in foreign}
        if foreign:
            described = ", ".join(f"{env}'s {ratio:.2f}x" for env, ratio in gaps[own].items())
            print(f"  on {own}: its own networks {losses[own][own]:.4f}; {described} that")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(
                {"arguments": vars(args), "losses": losses, "gap_ratios": gaps}, handle, indent=2
            )


if __name__ == "__main__":
    main()
