"""The viewer's scene nodes, drawn on a viser scene (`viser.ViserServer.scene`), shared by the
run viewer and the live one so both look the same.

World frame: the scene's first used camera (x right, y down, z forward, metres), shown with -y
up. Node names (the tests look them up): `NODE_*` below.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import viser.transforms as vtf

NODE_ESTIMATE = "/paths/estimate"
NODE_ODOMETRY = "/paths/odometry"
NODE_TRUTH = "/paths/ground_truth"
NODE_KEYFRAMES = "/keyframes"  # one frustum per keyframe below it: /keyframes/<frame index>
NODE_MAP = "/map/estimate"
NODE_REFERENCE = "/map/reference"
NODE_LOOPS_ACCEPTED = "/loops/accepted"
NODE_LOOPS_REJECTED = "/loops/rejected"
NODE_CAMERA = "/replay/camera"
NODE_PATH_SO_FAR = "/replay/path"

#: what the colours mean, for the viewers' side panels
LEGEND = (
    "orange: the estimate (dark: up to the slider's frame, red frustum: its camera) · "
    "blue: odometry only · black: ground truth · green: accepted loops · "
    "magenta: rejected loop candidates"
)

COLOUR_ESTIMATE = (255, 140, 0)
COLOUR_ODOMETRY = (70, 130, 230)
COLOUR_TRUTH = (40, 40, 40)
COLOUR_KEYFRAME = (120, 120, 120)
COLOUR_CAMERA = (220, 30, 30)
COLOUR_PATH_SO_FAR = (190, 70, 0)
COLOUR_ACCEPTED = (30, 170, 60)
COLOUR_REJECTED = (200, 40, 200)

#: vertical field of view of the frustums: KITTI's normalised intrinsics (fy = 1.92 H, as the
#: datasets' loaders), since a run folder does not keep the camera's
FRUSTUM_FOV_RAD = 2 * math.atan(1 / (2 * 1.92))
DEFAULT_ASPECT = 320 / 96


def view_scale(T_world_cam: np.ndarray) -> float:
    """A length for frustums and line widths: 3 % of the path's extent, at least 0.2 m."""
    positions = np.asarray(T_world_cam)[:, :3, 3]
    extent = float(np.ptp(positions, axis=0).max()) if len(positions) else 0.0
    return max(0.03 * extent, 0.2)


def pose_args(T_world_cam: np.ndarray) -> dict[str, np.ndarray]:
    """viser's `wxyz` and `position` of a (4, 4) pose."""
    T = np.asarray(T_world_cam, np.float64)
    return {"wxyz": vtf.SO3.from_matrix(T[:3, :3]).wxyz, "position": T[:3, 3]}


def draw_path(scene, name: str, T_world_cam: np.ndarray, colour, width: float, visible=True):
    """The camera centres of (N, 4, 4) poses joined in order (nothing below two poses)."""
    positions = np.asarray(T_world_cam, np.float64)[:, :3, 3]
    if len(positions) < 2:
        scene.remove_by_name(name)
        return None
    segments = np.stack([positions[:-1], positions[1:]], axis=1).astype(np.float32)
    return scene.add_line_segments(
        name, segments, colour, thickness=width, thickness_units="world", visible=visible
    )


def draw_links(scene, name: str, starts: np.ndarray, ends: np.ndarray, colour, width, visible):
    """Straight links between (L, 3) start and end points (removed when there are none)."""
    if not len(starts):
        scene.remove_by_name(name)
        return None
    segments = np.stack([starts, ends], axis=1).astype(np.float32)
    return scene.add_line_segments(
        name, segments, colour, thickness=width, thickness_units="world", visible=visible
    )


def draw_frustum(
    scene,
    name: str,
    T_world_cam: np.ndarray,
    size: float,
    image: np.ndarray | None = None,
    colour=COLOUR_KEYFRAME,
    visible: bool = True,
):
    """A camera frustum at a pose, with its (H, W, 3) uint8 RGB image where there is one."""
    aspect = DEFAULT_ASPECT if image is None else image.shape[1] / image.shape[0]
    return scene.add_camera_frustum(
        name,
        fov=FRUSTUM_FOV_RAD,
        aspect=aspect,
        scale=size,
        thickness=size * 0.03,
        color=colour,
        image=image,
        format="jpeg",
        visible=visible,
        **pose_args(T_world_cam),
    )


def draw_points(scene, name: str, points: np.ndarray, colours: np.ndarray, size: float, visible):
    """A point cloud: (P, 3) metres, (P, 3) uint8 colours."""
    return scene.add_point_cloud(
        name,
        np.asarray(points, np.float32),
        np.asarray(colours, np.uint8),
        point_size=size,
        visible=visible,
    )


def error_colours(error_m: np.ndarray, limit_m: float | None = None) -> np.ndarray:
    """(P,) distances as (P, 3) uint8 RGB (turbo: blue near 0, red at `limit_m`, default the
    95th percentile)."""
    error_m = np.asarray(error_m, np.float64)
    if limit_m is None:
        limit_m = float(np.percentile(error_m, 95)) if len(error_m) else 1.0
    scaled = np.clip(error_m / max(limit_m, 1e-6), 0.0, 1.0)
    bgr = cv2.applyColorMap((scaled * 255).astype(np.uint8)[:, None], cv2.COLORMAP_TURBO)
    return bgr[:, 0, ::-1].copy()
