"""What the viewer reads of a run folder: the runs under a folder (one run, or a protocol's
replicates x strategies x streams) and, per scene, the files `deploy.outputs` and the SLAM
backend wrote. Every file but trajectory.txt is optional: a scene shows what it has (a
committed result keeps only the trajectories; `outputs.frames=true` adds the pictures), and a
running scene shows the frames written so far.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from continual_slam.errors import UserError
from continual_slam.evaluation.frame_images import DEPTH_SUFFIX, FRAMES_DIR, IMAGE_SUFFIX
from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.slam.dense_map import read_ply

TRAJECTORY_FILE = "trajectory.txt"


class RunFolderError(UserError, ValueError):
    """A folder the viewer cannot show, naming it and what is wrong."""


@dataclass(frozen=True)
class LoopLink:
    """One loop candidate of loops.json: the frames it joins and whether it was accepted."""

    frame_earlier: int
    frame_later: int
    accepted: bool
    reason: str
    similarity: float | None


@dataclass
class SceneData:
    """One scene folder's contents.

    - `frame_indices`: (N,) the used frames; `T_world_cam`: (N, 4, 4) the estimate (optimised
      where the backend closed loops); `T_world_cam_odometry`: (N, 4, 4) odometry only, or None;
      `T_world_cam_truth`: (N, 4, 4) the ground truth in the estimate's world frame (the first
      used frame's camera), or None.
    - `map_points` (P, 3) metres / `map_colours` (P, 3) uint8 of map.ply, `map_error_m` (P,)
      each point's distance to the nearest point of map_reference.ply; `reference_points` /
      `reference_colours` of map_reference.ply; None where the files are missing.
    - `loops`: the candidates of loops.json; `frames`: frames.csv's rows by frame index (numbers
      parsed, empty cells None); `images` / `depths`: frame index -> picture file.
    """

    name: str
    folder: Path
    frame_indices: np.ndarray
    T_world_cam: np.ndarray
    T_world_cam_odometry: np.ndarray | None = None
    T_world_cam_truth: np.ndarray | None = None
    map_points: np.ndarray | None = None
    map_colours: np.ndarray | None = None
    map_error_m: np.ndarray | None = None
    reference_points: np.ndarray | None = None
    reference_colours: np.ndarray | None = None
    loops: list[LoopLink] = field(default_factory=list)
    frames: dict[int, dict[str, float | str | None]] = field(default_factory=dict)
    images: dict[int, Path] = field(default_factory=dict)
    depths: dict[int, Path] = field(default_factory=dict)

    def pose_index(self, frame_index: int) -> int | None:
        """The row of `frame_index` in the trajectory, None for a frame that was not used."""
        rows = np.flatnonzero(self.frame_indices == frame_index)
        return int(rows[0]) if len(rows) else None


def find_runs(root: Path) -> dict[str, Path]:
    """The run folders at or under `root` (those with a scenes/ folder), by their path relative
    to `root` ('.' for root itself), sorted; a protocol folder gives one per replicate, strategy
    and stream."""
    root = Path(root)
    if not root.is_dir():
        raise RunFolderError(f"{root}: no such folder")
    runs = {}
    for scenes in sorted(root.rglob("scenes")):
        if scenes.is_dir() and ".hydra" not in scenes.parts:
            run = scenes.parent
            runs[str(run.relative_to(root)) if run != root else "."] = run
    if not runs:
        raise RunFolderError(f"{root}: no run folder (a folder with scenes/) at or under it")
    return runs


def scene_names(run: Path) -> list[str]:
    """The scene folders of a run that have a trajectory, in the stream's order."""
    scenes = Path(run) / "scenes"
    return sorted(d.name for d in scenes.iterdir() if (d / TRAJECTORY_FILE).is_file())


def load_scene(folder: Path) -> SceneData:
    """A scene folder's files as SceneData; a malformed file raises RunFolderError naming it."""
    folder = Path(folder)
    try:
        T_world_cam = read_kitti_poses(folder / TRAJECTORY_FILE)
        frame_indices = _frame_indices(folder, len(T_world_cam))
        data = SceneData(folder.name, folder, frame_indices, T_world_cam)
        data.T_world_cam_odometry = _optional_poses(folder / "trajectory_odometry.txt", T_world_cam)
        data.T_world_cam_truth = _optional_poses(folder / "ground_truth.txt", T_world_cam)
        if (folder / "map.ply").is_file():
            data.map_points, data.map_colours = read_ply(folder / "map.ply")
        if (folder / "map_reference.ply").is_file():
            data.reference_points, data.reference_colours = read_ply(folder / "map_reference.ply")
        if data.map_points is not None and data.reference_points is not None:
            data.map_error_m = _nearest_distance(data.map_points, data.reference_points)
        data.loops = _loops(folder / "loops.json")
        data.frames = _frames(folder / "frames.csv")
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as error:
        if isinstance(error, RunFolderError):
            raise
        raise RunFolderError(f"{folder}: {error}") from error
    data.images, data.depths = _pictures(folder / FRAMES_DIR)
    return data


def _frame_indices(folder: Path, count: int) -> np.ndarray:
    path = folder / "frame_indices.txt"
    if not path.is_file():
        return np.arange(count)
    indices = np.loadtxt(path, dtype=int, ndmin=1)
    if len(indices) != count:
        raise RunFolderError(f"{path}: {len(indices)} frame indices for {count} poses")
    return indices


def _optional_poses(path: Path, T_world_cam: np.ndarray) -> np.ndarray | None:
    if not path.is_file():
        return None
    poses = read_kitti_poses(path)
    if len(poses) != len(T_world_cam):
        raise RunFolderError(f"{path}: {len(poses)} poses for {len(T_world_cam)} in trajectory")
    return poses


def _nearest_distance(points: np.ndarray, reference: np.ndarray) -> np.ndarray | None:
    if not len(reference) or not len(points):
        return None
    distance, _ = cKDTree(reference).query(points)
    return distance.astype(np.float32)


def _loops(path: Path) -> list[LoopLink]:
    if not path.is_file():
        return []
    report = json.loads(path.read_text())
    return [
        LoopLink(
            int(loop["frame_earlier"]),
            int(loop["frame_later"]),
            loop["reason"] == "accepted",
            str(loop["reason"]),
            None if loop.get("similarity") is None else float(loop["similarity"]),
        )
        for loop in report.get("loops", [])
    ]


def _frames(path: Path) -> dict[int, dict[str, float | str | None]]:
    if not path.is_file():
        return {}
    with path.open(newline="") as file:
        return {int(row["frame_index"]): _parsed(row) for row in csv.DictReader(file)}


def _parsed(row: dict[str, str]) -> dict[str, float | str | None]:
    values: dict[str, float | str | None] = {}
    for key, text in row.items():
        if text == "" or text is None:
            values[key] = None
            continue
        try:
            number = float(text)
        except ValueError:
            values[key] = text
        else:
            values[key] = number if math.isfinite(number) else None
    return values


def _pictures(folder: Path) -> tuple[dict[int, Path], dict[int, Path]]:
    images, depths = {}, {}
    if folder.is_dir():
        for path in folder.iterdir():
            for suffix, found in ((IMAGE_SUFFIX, images), (DEPTH_SUFFIX, depths)):
                stem = path.name[: -len(suffix)]
                if path.name.endswith(suffix) and stem.isdigit():
                    found[int(stem)] = path
    return images, depths
