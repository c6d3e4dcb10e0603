"""A small run folder written with the project's own writers, for the viewer's tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from continual_slam.evaluation.frame_diagnostics import FrameRecord, write_frames_csv
from continual_slam.evaluation.frame_images import write_depth_image, write_frame_image
from continual_slam.evaluation.trajectory_io import format_kitti_poses
from continual_slam.slam.dense_map import ply_bytes

SCENE = "00_kitti_like_loop_kitti_like_loop_00"
USED_FRAMES = [0, 1, 2, 4, 5, 6, 7, 8, 9, 10, 11, 12]  # frame 3 skipped
#: loops.json's candidates: (frame_earlier, frame_later, reason)
LOOPS = [(0, 11, "accepted"), (1, 12, "accepted"), (2, 10, "photometric_error")]
MAP_POINTS = 50
REFERENCE_POINTS = 40


def circle_poses(count: int, radius_m: float = 5.0) -> np.ndarray:
    """(count, 4, 4) a camera driving a circle in the x-z plane, looking along its path."""
    poses = np.tile(np.eye(4), (count, 1, 1))
    for i, angle in enumerate(np.linspace(0, 2 * np.pi, count, endpoint=False)):
        c, s = np.cos(angle), np.sin(angle)
        poses[i, :3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
        poses[i, :3, 3] = [radius_m * (1 - c), 0.0, radius_m * s]
    return poses


def write_run_folder(root: Path, pictures: bool = True) -> Path:
    """A run folder with one gtsam-like scene: trajectory, odometry, ground truth, map and
    reference, loops.json, frames.csv and (with `pictures`) the frames/ pictures."""
    scene = Path(root) / "scenes" / SCENE
    scene.mkdir(parents=True)
    truth = circle_poses(len(USED_FRAMES))
    estimate = truth.copy()
    estimate[:, :3, 3] *= 1.05
    odometry = truth.copy()
    odometry[:, :3, 3] *= 1.2
    for name, poses in (
        ("trajectory.txt", estimate),
        ("trajectory_odometry.txt", odometry),
        ("ground_truth.txt", truth),
    ):
        (scene / name).write_text(format_kitti_poses(poses))
    (scene / "frame_indices.txt").write_text("".join(f"{i}\n" for i in USED_FRAMES))
    rng = np.random.default_rng(0)
    reference = rng.uniform(-5, 5, (REFERENCE_POINTS, 3)).astype(np.float32)
    points = np.concatenate([reference, reference[: MAP_POINTS - REFERENCE_POINTS] + 1.0])
    colours = rng.integers(0, 255, (len(points), 3), dtype=np.uint8)
    (scene / "map.ply").write_bytes(ply_bytes(points.astype(np.float32), colours))
    (scene / "map_reference.ply").write_bytes(ply_bytes(reference, colours[:REFERENCE_POINTS]))
    loops = [
        {"frame_earlier": a, "frame_later": b, "reason": reason, "similarity": 0.9}
        for a, b, reason in LOOPS
    ]
    (scene / "loops.json").write_text(json.dumps({"loops": loops}))
    records = [
        FrameRecord(i, None if i in USED_FRAMES else "min_distance", timestamp_s=0.1 * i)
        for i in range(USED_FRAMES[-1] + 1)
    ]
    write_frames_csv(scene / "frames.csv", records, ["expert"])
    if pictures:
        for i in USED_FRAMES:
            write_frame_image(scene, i, rng.uniform(0, 1, (16, 48, 3)))
            write_depth_image(scene, i, rng.uniform(1, 10, (16, 48)))
    return Path(root)
