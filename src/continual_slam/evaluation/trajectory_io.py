"""Reading and writing trajectories in the KITTI odometry format (3x4 row-major per line)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def read_kitti_poses(path: str | Path) -> np.ndarray:
    """(N, 4, 4) T_world_cam from a KITTI pose file; malformed lines name the file and line."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pose file {path} does not exist")
    poses = []
    for line_number, line in enumerate(path.read_text().splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if len(words) != 12:
            raise ValueError(f"{path}:{line_number}: expected 12 numbers, got {len(words)}")
        try:
            values = [float(w) for w in words]
        except ValueError:
            raise ValueError(f"{path}:{line_number}: not a number in {line.strip()!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{path}:{line_number}: non-finite value in {line.strip()!r}")
        pose = np.eye(4)
        pose[:3, :4] = np.reshape(values, (3, 4))
        poses.append(pose)
    if not poses:
        raise ValueError(f"pose file {path} holds no poses")
    return np.stack(poses)


def format_kitti_poses(T_world_cam: np.ndarray) -> str:
    """(N, 4, 4) -> the text of a KITTI pose file."""
    rows = np.asarray(T_world_cam, np.float64)[:, :3, :4].reshape(-1, 12)
    return "".join(" ".join(f"{v:.9e}" for v in row) + "\n" for row in rows)
