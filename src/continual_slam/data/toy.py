"""A minimal in-memory street scene with exact depth and poses, for tests and quick runs.

A camera drives along a straight street between two textured building walls over a textured
ground plane; the sky is at infinity. Appearance is a function of the world point only, so a
point looks the same from every view and photometric warping with the true depth and pose is
exact up to interpolation. The full procedural multi-environment world lives in
`continual_slam.synthetic`; this scene is the smallest thing that a depth + pose network can
learn from.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from continual_slam.data.masks import box_file_to_valid_mask
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

CAMERA_HEIGHT_M = 1.6
STREET_HALF_WIDTH_M = 6.0
WALL_HEIGHT_M = 9.0


def _texture(a: np.ndarray, b: np.ndarray, tint: np.ndarray) -> np.ndarray:
    """Smooth multi-frequency pattern of two surface coordinates (metres) -> RGB (..., 3)."""
    pattern = (
        0.5
        + 0.18 * np.sin(2.1 * a + 0.7) * np.cos(1.3 * b)
        + 0.12 * np.sin(5.3 * a - 3.1 * b)
        + 0.08 * np.cos(9.7 * b + 2.0 * a + 1.1)
    )
    return np.clip(pattern[..., None] * tint, 0.0, 1.0)


def render_street(
    T_world_cam: np.ndarray, K: np.ndarray, height: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast the street for one camera.

    T_world_cam: (4, 4) camera-to-world (x right, y down, z forward); K: (3, 3).
    Returns rgb (H, W, 3) in [0, 1] and z-depth (H, W) in metres, inf where the ray sees sky.
    """
    u, v = np.meshgrid(np.arange(width) + 0.0, np.arange(height) + 0.0)
    rays_cam = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T  # z component == 1
    rays_world = rays_cam @ T_world_cam[:3, :3].T
    origin = T_world_cam[:3, 3]
    depth = np.full((height, width), np.inf)
    rgb = np.empty((height, width, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ground = (CAMERA_HEIGHT_M - origin[1]) / rays_world[..., 1]
        t_left = (-STREET_HALF_WIDTH_M - origin[0]) / rays_world[..., 0]
        t_right = (STREET_HALF_WIDTH_M - origin[0]) / rays_world[..., 0]
    surfaces = [
        (t_ground, lambda p: _texture(p[..., 0], p[..., 2], np.array([0.55, 0.55, 0.5]))),
        (t_left, lambda p: _texture(p[..., 2], p[..., 1], np.array([0.95, 0.7, 0.5]))),
        (t_right, lambda p: _texture(p[..., 2] + 3.0, p[..., 1], np.array([0.5, 0.7, 0.95]))),
    ]
    for t, _ in surfaces:
        hit = np.isfinite(t) & (t > 0) & (t < depth)
        if t is not t_ground:  # walls end at the roof line; above it is sky
            hit &= origin[1] + t * rays_world[..., 1] > CAMERA_HEIGHT_M - WALL_HEIGHT_M
        depth[hit] = t[hit]
    sky = ~np.isfinite(depth)
    rgb[sky] = np.stack([0.6 + 0.0 * v[sky], 0.75 - 0.2 * v[sky] / height, 0.95 + 0.0 * v[sky]], -1)
    for t, texture in surfaces:
        hit = np.isfinite(t) & (t == depth)
        points = origin + t[hit][:, None] * rays_world[hit]
        rgb[hit] = texture(points)
    return rgb, depth


@DATASETS.register("toy")
class ToyScene:
    """A drive down the street: forward motion with a varying speed and a gentle weave.

    A scene of Frames (`scene[i]`, rendered lazily and cached) with its ground truth:
    `ground_truth_T_world_cam` (N, 4, 4) and `depth_m(i)` (1, H, W), inf for sky.
    boxes_dir: optional folder of dynamic-object box files `NNNNNN.txt` (see
    `continual_slam.data.masks`); pixels inside a box get valid_mask 0.
    """

    has_depth = True  # every frame has its exact depth

    def __init__(
        self,
        num_frames: int = 24,
        height: int = 64,
        width: int = 192,
        fps: float = 10.0,
        mean_speed_mps: float = 8.0,
        seed: int = 0,
        environment: str = "toy",
        boxes_dir: str | Path | None = None,
    ) -> None:
        if num_frames < 3:
            raise ValueError(f"a scene needs at least 3 frames for one triplet, got {num_frames}")
        rng = np.random.default_rng(seed)
        self.scene_name = f"toy_{seed:02d}"
        self.environment = environment
        self.height, self.width = height, width
        self.boxes_dir = None if boxes_dir is None else Path(boxes_dir)
        focal = 0.58 * width  # KITTI-like horizontal field of view of about 82 degrees
        self.K = np.array([[focal, 0, width / 2], [0, focal, height / 2], [0, 0, 1]], np.float64)
        self.times_s = np.arange(num_frames) / fps
        phase = rng.uniform(0, 2 * math.pi)
        self.speeds_mps = mean_speed_mps * (1 + 0.3 * np.sin(0.8 * self.times_s + phase))
        yaw = 0.08 * np.sin(0.6 * self.times_s + phase)
        position = np.array([rng.uniform(-1.5, 1.5), 0.0, 0.0])
        poses = []
        for i in range(num_frames):
            if i > 0:
                dt = self.times_s[i] - self.times_s[i - 1]
                step = 0.5 * (self.speeds_mps[i] + self.speeds_mps[i - 1]) * dt
                heading = 0.5 * (yaw[i] + yaw[i - 1])
                position = position + step * np.array([math.sin(heading), 0.0, math.cos(heading)])
            c, s = math.cos(yaw[i]), math.sin(yaw[i])
            T = np.eye(4)
            T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
            T[:3, 3] = position
            poses.append(T)
        self.ground_truth_T_world_cam = np.stack(poses)
        self._cache: dict[int, tuple[Frame, Tensor]] = {}

    def __len__(self) -> int:
        return len(self.times_s)

    def _render(self, index: int) -> tuple[Frame, Tensor]:
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} out of range for a scene of {len(self)} frames")
        if index not in self._cache:
            T_world_cam = self.ground_truth_T_world_cam[index]
            rgb, depth = render_street(T_world_cam, self.K, self.height, self.width)
            mask = None
            if self.boxes_dir is not None:
                box_file = self.boxes_dir / f"{index:06d}.txt"
                mask = box_file_to_valid_mask(box_file, self.height, self.width)
            frame = Frame(
                image=torch.from_numpy(rgb).permute(2, 0, 1).float().contiguous(),
                K=torch.from_numpy(self.K).float(),
                timestamp_s=float(self.times_s[index]),
                speed_mps=float(self.speeds_mps[index]),
                index=index,
                valid_mask=mask,
            )
            self._cache[index] = (frame, torch.from_numpy(depth).float()[None])
        return self._cache[index]

    def __getitem__(self, index: int) -> Frame:
        return self._render(index)[0]

    def depth_m(self, index: int) -> Tensor:
        """(1, H, W) ground-truth z-depth in metres, inf for sky."""
        return self._render(index)[1]
