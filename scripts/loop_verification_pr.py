"""Precision and recall of loop verification on synthetic revisits, where ground truth is known.

    python scripts/loop_verification_pr.py --weights RUN/pretrain/weights.pt --out pr.json
    python scripts/loop_verification_pr.py --experiment loop --weights W.pt \
        --override stream.height=32 stream.width=96 slam.verifier.threshold=relative \
        --table docs/results/loop_verification

Composes ``train.py experiment=<--experiment> slam=gtsam <--override ...>`` (default ``loop``;
``--override`` takes Hydra overrides) and takes its last
deployment scene (it must lap, as experiment=loop's and experiment=smoke's do) plus a scene of
another city (``--other-scene``, 60 frames, same image size).
Every second-lap frame j is paired with

- its ground-truth nearest first-lap frame i (outside the detector's ``exclude_recent``): a TRUE
  candidate when the two cameras are within ``--true-distance-m`` and ``--true-angle-deg``;
- ``--false-per-frame`` earlier frames of the same scene at least ``--false-distance-m`` away and
  the same number of frames of the other scene: FALSE candidates.

Each pair gets what the backend would give it (the DepthNet's depth of frame j, the PoseNet's
loop transform, the running odometry-step reference at frame j with keyframes every
``slam.dense_map.keyframe_every`` frames) and goes through the composed config's verifier and,
for comparison, absolute thresholds (``--absolute``). The networks stay fixed (no online
adaptation); the detector is left out (every labelled pair is verified). Prints a table and
writes the pairs and the counts to ``--out``; ``--table DIR`` also writes DIR/table.json (one
row per rule, with the command and the git commit) for ``cslam results render``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from continual_slam.deploy.build import build_networks
from continual_slam.evaluation.loop_metrics import pose_distance
from continual_slam.evaluation.table_result import write_table_result
from continual_slam.networks.checkpoints import load_weights
from continual_slam.slam.gtsam_backend import loop_transform
from continual_slam.slam.loop_verification import PhotometricVerifier, warp_error
from continual_slam.slam.reference_error import OdometryErrorReference

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="loop")
    parser.add_argument("--override", nargs="*", default=[], help="Hydra overrides")
    parser.add_argument("--table", type=Path, help="also write DIR/table.json for the docs")
    parser.add_argument("--weights", type=Path, help="native weights.pt; random init when left out")
    parser.add_argument("--other-scene", default="kitti_like:1", help="ENVIRONMENT:SCENE")
    parser.add_argument(
        "--exclude-recent", type=int, help="default: the composed slam.detector.exclude_recent"
    )
    parser.add_argument("--true-distance-m", type=float, default=2.0)
    parser.add_argument("--true-angle-deg", type=float, default=15.0)
    parser.add_argument("--false-distance-m", type=float, default=15.0)
    parser.add_argument("--false-per-frame", type=int, default=1)
    parser.add_argument("--absolute", type=float, nargs="*", default=[0.15, 0.35])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("loop_verification_pr.json"))
    return parser.parse_args(argv)


@torch.no_grad()
def depths(depth_net, frames) -> list[torch.Tensor]:
    """(1, H, W) predicted depth in metres of every frame."""
    return [depth_net(frame.image[None]).depth[0] for frame in frames]


def odometry_references(pose_net, frames, depth, keyframe_every: int, window: int) -> list:
    """The backend's running odometry-step reference after each frame (None before the first
    keyframe step): steps warped at keyframes only, as GtsamBackend does outside candidates."""
    reference, values = OdometryErrorReference(window), [None]
    for k in range(1, len(frames)):
        if k % keyframe_every == 0:
            T_prev_cur = loop_transform(pose_net, frames[k - 1].image[None], frames[k].image[None])
            error, _ = warp_error(
                frames[k].image, frames[k - 1].image, depth[k], frames[k].K, T_prev_cur
            )
            if error is not None:
                reference.add(error)
        values.append(reference.value())
    return values


def labelled_pairs(T_world_cam, first_revisit: int, exclude: int, other_count: int, args):
    """(kind, earlier index, later index, distance m, angle deg) rows; kind: true, false_same,
    false_other (earlier index into the other scene, no distance)."""
    rng = np.random.default_rng(args.seed)
    rows = []
    for j in range(first_revisit, len(T_world_cam)):
        earlier = np.arange(0, max(j - exclude, 0))
        if len(earlier) == 0:
            continue
        geometry = [pose_distance(T_world_cam[i], T_world_cam[j]) for i in earlier]
        nearest = int(np.argmin([d for d, _ in geometry]))
        distance, angle = geometry[nearest]
        if distance <= args.true_distance_m and angle <= args.true_angle_deg:
            rows.append(("true", int(earlier[nearest]), j, distance, angle))
        far = [i for i, (d, _) in enumerate(geometry) if d >= args.false_distance_m]
        for i in rng.choice(far, size=min(args.false_per_frame, len(far)), replace=False):
            rows.append(("false_same", int(i), j, *geometry[int(i)]))
        for i in rng.choice(other_count, size=args.false_per_frame, replace=False):
            rows.append(("false_other", int(i), j, None, None))
    return rows


def precision_recall(records: list[dict], rule: str) -> dict:
    """Counts, precision and recall of one rule's accepted flags."""
    true_positive = sum(r["true"] and r[rule] for r in records)
    false_positive = sum(not r["true"] and r[rule] for r in records)
    positives = sum(r["true"] for r in records)
    accepted = true_positive + false_positive
    return {
        "accepted_true": true_positive,
        "accepted_false": false_positive,
        "true_candidates": positives,
        "false_candidates": len(records) - positives,
        "precision": true_positive / accepted if accepted else None,
        "recall": true_positive / positives if positives else None,
    }


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    started = time.perf_counter()
    environment, scene_index = args.other_scene.split(":")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", [f"experiment={args.experiment}", "slam=gtsam", *args.override])
    torch.manual_seed(args.seed)
    depth_net, pose_net = build_networks(cfg.model)
    if args.weights is not None:
        load_weights(args.weights, depth_net, pose_net)
    depth_net.eval(), pose_net.eval()
    scene = instantiate(cfg.stream.scenes[-1])
    other_cfg = {**OmegaConf.to_container(cfg.stream.scenes[-1], resolve=True)}
    other_cfg.update(environment=environment, scene=int(scene_index), num_frames=60)
    other = instantiate(other_cfg)
    frames = [scene[i] for i in range(len(scene))]
    other_frames = [other[i] for i in range(len(other))]
    first_revisit = scene.manifest["first_revisit_frame"]
    if first_revisit is None:
        raise SystemExit(f"experiment={args.experiment}'s first scene never revisits a place")

    verifier: PhotometricVerifier = instantiate(cfg.slam.verifier)
    absolute = {
        f"absolute_{value:g}": PhotometricVerifier("absolute", max_photometric_error=value)
        for value in args.absolute
    }
    depth = depths(depth_net, frames)
    references = odometry_references(
        pose_net, frames, depth, int(cfg.slam.dense_map.keyframe_every), verifier.reference_window
    )
    rows = labelled_pairs(
        scene.ground_truth_T_world_cam,
        first_revisit,
        int(
            cfg.slam.detector.exclude_recent if args.exclude_recent is None else args.exclude_recent
        ),
        len(other_frames),
        args,
    )
    records = []
    for kind, i, j, distance, angle in rows:
        earlier = (other_frames if kind == "false_other" else frames)[i].image
        T_earlier_later = loop_transform(pose_net, earlier[None], frames[j].image[None])
        check_args = (frames[j].image, earlier, depth[j], frames[j].K, T_earlier_later)
        check = verifier(*check_args, reference_error=references[j])
        record = {
            "kind": kind,
            "true": kind == "true",
            "frame_earlier": i,
            "frame_later": j,
            "distance_m": distance,
            "angle_deg": angle,
            "loop_translation_m": float(np.linalg.norm(T_earlier_later[:3, 3])),
            "reason": check.reason,
            "photometric_error": check.photometric_error,
            "overlap": check.overlap,
            "reference_error": references[j],
            "default": check.accepted,
        }
        for name, rule in absolute.items():
            record[name] = rule(*check_args).accepted
        records.append(record)

    rules = ["default", *absolute]
    results = {rule: precision_recall(records, rule) for rule in rules}
    print(f"verifier (slam=gtsam, experiment={args.experiment}): {dict(cfg.slam.verifier)}")
    print(f"{'rule':<16} {'precision':>9} {'recall':>7}  accepted true/false of true/false")
    for rule, result in results.items():
        precision, recall = result["precision"], result["recall"]
        print(
            f"{rule:<16} {'-' if precision is None else f'{precision:.3f}':>9} "
            f"{'-' if recall is None else f'{recall:.3f}':>7}  {result['accepted_true']}/"
            f"{result['accepted_false']} of {result['true_candidates']}/"
            f"{result['false_candidates']}"
        )
    args.out.write_text(
        json.dumps(
            {
                "settings": {
                    **{k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                    "verifier": OmegaConf.to_container(cfg.slam.verifier, resolve=True),
                    "scene": getattr(scene, "scene_name", None),
                    "first_revisit_frame": first_revisit,
                },
                "results": results,
                "pairs": records,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {args.out}")
    if args.table is not None:
        argv_text = shlex.join(argv if argv is not None else sys.argv[1:])
        write_table(args.table, results, cfg, scene, first_revisit, argv_text, started)


RULE_NAMES = {"default": "the composed verifier"}


def write_table(folder: Path, results: dict, cfg, scene, first_revisit, argv_text, started):
    """folder/table.json: precision and recall per rule, for `cslam results render`."""
    verifier = OmegaConf.to_container(cfg.slam.verifier, resolve=True)
    composed = (
        f"relative, ratio {verifier['max_error_ratio']:g}"
        if verifier["threshold"] == "relative"
        else f"absolute {verifier['max_photometric_error']:g}"
    )
    rows = []
    for rule, result in results.items():
        name = f"{composed} (composed)" if rule == "default" else rule.replace("_", " ")
        rows.append(
            [
                name,
                result["precision"],
                result["recall"],
                result["accepted_true"],
                result["accepted_false"],
                result["true_candidates"],
                result["false_candidates"],
            ]
        )
    table = {
        "title": "Loop verification: precision and recall",
        "columns": [
            "Rule",
            "Precision",
            "Recall",
            "Accepted true",
            "Accepted false",
            "True pairs",
            "False pairs",
        ],
        "rows": rows,
        "formats": {"1": ".2f", "2": ".2f", "3": "d", "4": "d", "5": "d", "6": "d"},
        "notes": [
            f"One run, networks fixed (no online adaptation), every labelled pair verified. "
            f"Scene {getattr(scene, 'scene_name', '?')} ({cfg.stream.height}x{cfg.stream.width}), "
            f"first revisit at frame {first_revisit}."
        ],
    }
    command = f"python scripts/loop_verification_pr.py {argv_text}"
    print(f"wrote {write_table_result(folder, table, command, started)}")


if __name__ == "__main__":
    main()
