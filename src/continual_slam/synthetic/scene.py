"""A synthetic scene: one drive through one environment's city, with exact ground truth.

Scene k of an environment is fully determined by (environment, k): its seed comes from the
environment's name, seed and k. Even scenes drive laps round a block and revisit their start (a
loop closure); odd scenes are open drives that never come back to a place they have seen.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from continual_slam.synthetic.environments import EnvironmentSpec, resolve_environment
from continual_slam.synthetic.layout import (
    STREETS_PER_SIDE,
    generate_grid,
    generate_layout,
    lane_offset,
)
from continual_slam.synthetic.motion import PathTooShortError, Trajectory, drive
from continual_slam.synthetic.renderer import RenderedFrame, Renderer
from continual_slam.synthetic.route import Route, build_path, loop_route, open_route

MARGIN_BLOCKS = 5  # blocks built around the route: a street view reaches a few blocks away
REVISIT_RADIUS_M = 3.0
REVISIT_MIN_DRIVE_M = 50.0
STOP_BEFORE_NODE_M = 3.0


def scene_seed(env: EnvironmentSpec, scene_index: int) -> int:
    """A stable 32-bit seed for scene ``scene_index`` of ``env`` (independent of Python's hash)."""
    key = f"{env.name}/{env.seed}/{scene_index}".encode()
    return int(hashlib.sha256(key).hexdigest()[:8], 16)


def intrinsics(env: EnvironmentSpec, height: int, width: int) -> np.ndarray:
    """(3, 3) K of the environment's camera for an image of height x width pixels."""
    cx_ratio, cy_ratio = env.principal_point_ratio
    return np.array(
        [
            [env.focal_x_ratio * width, 0.0, cx_ratio * width],
            [0.0, env.focal_y_ratio * height, cy_ratio * height],
            [0.0, 0.0, 1.0],
        ]
    )


def first_revisit(positions_m: np.ndarray, distance_m: np.ndarray) -> int | None:
    """First frame within REVISIT_RADIUS_M of a frame driven REVISIT_MIN_DRIVE_M or more before
    it (a loop closure), or None. positions_m (N, 3), distance_m (N,) along the path."""
    chunk = 256  # rows at a time: long scenes would need an N x N matrix otherwise
    for start in range(0, len(positions_m), chunk):
        rows = slice(start, start + chunk)
        gaps = np.linalg.norm(positions_m[rows, None] - positions_m[None], axis=-1)
        earlier = distance_m[rows, None] - distance_m[None] >= REVISIT_MIN_DRIVE_M
        revisits = np.flatnonzero(((gaps < REVISIT_RADIUS_M) & earlier).any(axis=1))
        if revisits.size:
            return start + int(revisits[0])
    return None


class SyntheticScene:
    """Scene ``scene_index`` of an environment: trajectory, intrinsics and rendered frames.

    times_s, speeds_mps: (N,); T_world_cam: (N, 4, 4) camera-to-world with the world frame the
    first camera's (KITTI convention); K: (3, 3) at height x width. Frames render on demand.
    """

    def __init__(
        self,
        environment: str | Mapping[str, Any] | EnvironmentSpec,
        scene_index: int,
        num_frames: int,
        height: int | None = None,
        width: int | None = None,
    ) -> None:
        self.env = resolve_environment(environment)
        if int(num_frames) < 1:
            raise ValueError(f"a scene needs at least one frame, got num_frames={num_frames}")
        if int(scene_index) < 0:
            raise ValueError(f"scene indices start at 0, got {scene_index}")
        self.height = int(height) if height is not None else self.env.image_height
        self.width = int(width) if width is not None else self.env.image_width
        if self.height < 8 or self.width < 8:
            raise ValueError(f"image size must be at least 8x8, got {self.height}x{self.width}")
        self.scene_index, self.num_frames = int(scene_index), int(num_frames)
        self.seed = scene_seed(self.env, self.scene_index)
        self.is_loop = self.scene_index % 2 == 0
        self.K = intrinsics(self.env, self.height, self.width)
        self.route, self.trajectory = self._plan()
        nodes = np.array(self.route.nodes)
        low = np.maximum(nodes.min(axis=0) - MARGIN_BLOCKS, -STREETS_PER_SIDE)
        high = np.minimum(nodes.max(axis=0) + MARGIN_BLOCKS, STREETS_PER_SIDE)
        self.layout = generate_layout(
            self.env, self.seed, (int(low[0]), int(high[0]), int(low[1]), int(high[1]))
        )
        self._renderer = Renderer(self.layout, self.env, self.K, self.height, self.width)

    @property
    def name(self) -> str:
        return f"{self.env.name}_{self.scene_index:02d}"

    def _plan(self) -> tuple[Route, Trajectory]:
        env = self.env
        grid = generate_grid(env, self.seed)
        duration = self.num_frames / env.fps
        length = 1.15 * env.cruise_speed_mps[1] * duration + 60.0  # more than can be driven
        stop_offset = max(0.5 * env.street_width_m[1], 0.8 * env.turn_radius_m)
        for attempt in range(6):
            rng = np.random.default_rng([self.seed, 2, attempt])
            if self.is_loop:
                route = loop_route(grid, rng, length)
            else:
                route = open_route(grid, rng, length, env.turn_probability)
            path = build_path(
                route.waypoints_xz, lane_offset(env), env.turn_radius_m, env.drive_on_left
            )
            candidates = path.node_s_m - stop_offset - STOP_BEFORE_NODE_M
            try:
                return route, drive(path, env, rng, self.num_frames, candidates)
            except PathTooShortError:
                length *= 1.6
        raise RuntimeError(f"could not plan a route for {self.num_frames} frames in {env.name}")

    def __len__(self) -> int:
        return self.num_frames

    @property
    def times_s(self) -> np.ndarray:
        return self.trajectory.times_s

    @property
    def speeds_mps(self) -> np.ndarray:
        return self.trajectory.speeds_mps

    @property
    def T_world_cam(self) -> np.ndarray:
        """(N, 4, 4) poses relative to the first camera, as KITTI's ground truth."""
        T_city_cam = self.trajectory.T_city_cam
        return np.linalg.inv(T_city_cam[0])[None] @ T_city_cam

    @property
    def first_revisit_frame(self) -> int | None:
        """First frame that comes back to a place seen 50 m or more before, or None."""
        return first_revisit(self.trajectory.T_city_cam[:, :3, 3], self.trajectory.distance_m)

    def render(self, index: int) -> RenderedFrame:
        """Frame ``index``: RGB in [0, 1] and z-depth (inf for sky) at height x width."""
        if not 0 <= index < self.num_frames:
            raise IndexError(f"frame {index} outside the scene's {self.num_frames} frames")
        noise_seed = int(np.random.default_rng([self.seed, 3, index]).integers(2**31))
        return self._renderer.render(self.trajectory.T_city_cam[index], noise_seed)
