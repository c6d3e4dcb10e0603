"""Vectorised ray casting against the ground plane and axis-aligned boxes.

Rays are ``origin + t * direction`` with directions scaled so their camera z component is 1:
the ray parameter t of a hit is then its z-depth along the optical axis. Boxes are culled per
frame (frustum, exact screen extent of the part in front of the camera) and tested per image
tile, nearest first, stopping once no remaining box can be nearer than what the tile already sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continual_slam.synthetic.layout import Boxes

NEAR_M = 0.05
TILE = (16, 32)  # pixels (rows, columns) per tile
CHUNK = 32  # boxes tested together within a tile
_CORNERS = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)], bool)  # of a box
_EDGES = np.array(
    [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
)


@dataclass
class Hits:
    """Per pixel (flattened, P = H * W): z-depth (inf for sky), box index (-1 for ground or
    sky) and the axis (0, 1, 2) of the box face hit (-1 for ground or sky)."""

    depth: np.ndarray
    box: np.ndarray
    axis: np.ndarray


def camera_rays(K: np.ndarray, R_city_cam: np.ndarray, height: int, width: int) -> np.ndarray:
    """(H * W, 3) float32 ray directions in the city frame, camera z component 1."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], -1)
    rays_cam = pixels @ np.linalg.inv(K).T
    return (rays_cam @ R_city_cam.T).astype(np.float32)


def _screen_extents(
    boxes: Boxes, index: np.ndarray, T_cam_city: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel bounds (n, 4) u_min, u_max, v_min, v_max, nearest z (n,) and a visibility mask (n,)
    of the given boxes; the part behind the camera is clipped away at NEAR_M."""
    lo, hi = boxes.lo[index].astype(np.float64), boxes.hi[index].astype(np.float64)
    corners = np.where(_CORNERS[None], hi[:, None], lo[:, None])  # (n, 8, 3)
    cam = corners @ T_cam_city[:3, :3].T + T_cam_city[:3, 3]
    a, b = cam[:, _EDGES[:, 0]], cam[:, _EDGES[:, 1]]  # (n, 12, 3)
    za, zb = a[..., 2:], b[..., 2:]
    crosses = (za - NEAR_M) * (zb - NEAR_M) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(crosses, (NEAR_M - za) / (zb - za), 0.0)
    clipped = np.where(crosses, a + fraction * (b - a), 0.0)  # (n, 12, 3) on the near plane
    points = np.concatenate([cam, clipped], axis=1)  # (n, 20, 3)
    valid = np.concatenate([cam[..., 2] >= NEAR_M, crosses[..., 0]], axis=1)
    z = np.where(valid, points[..., 2], np.inf)
    u = K[0, 0] * points[..., 0] / np.maximum(z, NEAR_M) + K[0, 2]
    v = K[1, 1] * points[..., 1] / np.maximum(z, NEAR_M) + K[1, 2]
    bounds = np.stack(
        [
            np.where(valid, u, np.inf).min(axis=1),
            np.where(valid, u, -np.inf).max(axis=1),
            np.where(valid, v, np.inf).min(axis=1),
            np.where(valid, v, -np.inf).max(axis=1),
        ],
        -1,
    )
    return bounds, z.min(axis=1), valid.any(axis=1)


def _slab(origin: np.ndarray, inv_dir: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(p, n) entry parameter of each ray into each box, inf where it misses.

    origin (3,), inv_dir (p, 3), lo / hi (n, 3). The camera is never inside a box, so a hit's
    entry parameter is positive.
    """
    t_near = np.full((inv_dir.shape[0], lo.shape[0]), -np.inf, np.float32)
    t_far = np.full_like(t_near, np.inf)
    for axis in range(3):
        inv = inv_dir[:, axis : axis + 1]
        t0 = (lo[None, :, axis] - origin[axis]) * inv
        t1 = (hi[None, :, axis] - origin[axis]) * inv
        np.maximum(t_near, np.minimum(t0, t1), out=t_near)
        np.minimum(t_far, np.maximum(t0, t1), out=t_far)
    return np.where((t_near <= t_far) & (t_near > 0), t_near, np.float32(np.inf))


def cast(
    boxes: Boxes,
    T_city_cam: np.ndarray,
    K: np.ndarray,
    height: int,
    width: int,
    max_distance_m: float,
) -> tuple[Hits, np.ndarray]:
    """Nearest hit of every pixel's ray; returns the hits and the (P, 3) ray directions."""
    R, origin64 = T_city_cam[:3, :3], T_city_cam[:3, 3]
    origin = origin64.astype(np.float32)
    rays = camera_rays(K, R, height, width)
    safe = np.where(np.abs(rays) < 1e-12, np.float32(1e-12), rays)
    inv_dir = (1.0 / safe).astype(np.float32)
    depth = np.full(height * width, np.inf, np.float32)
    down = rays[:, 1] > 1e-9  # the ground plane y = 0 lies below the camera
    depth[down] = -origin[1] / rays[down, 1]
    box = np.full(height * width, -1, np.int64)

    centre = 0.5 * (boxes.lo + boxes.hi)
    radius = 0.5 * np.linalg.norm(boxes.hi - boxes.lo, axis=1)
    near = np.flatnonzero(np.linalg.norm(centre - origin, axis=1) - radius < max_distance_m)
    T_cam_city = np.linalg.inv(T_city_cam)
    bounds, z_min, visible = _screen_extents(boxes, near, T_cam_city, K)
    on_screen = (
        visible
        & (bounds[:, 1] >= -0.5)
        & (bounds[:, 0] <= width - 0.5)
        & (bounds[:, 3] >= -0.5)
        & (bounds[:, 2] <= height - 0.5)
    )
    candidates, bounds, z_min = near[on_screen], bounds[on_screen], z_min[on_screen]
    order = np.argsort(z_min, kind="stable")
    candidates, bounds, z_min = candidates[order], bounds[order], z_min[order]
    tile_h, tile_w = TILE
    col0 = np.clip(np.floor((bounds[:, 0] + 0.5) / tile_w), 0, None)
    col1 = np.clip(np.floor((bounds[:, 1] + 0.5) / tile_w), None, (width - 1) // tile_w)
    row0 = np.clip(np.floor((bounds[:, 2] + 0.5) / tile_h), 0, None)
    row1 = np.clip(np.floor((bounds[:, 3] + 0.5) / tile_h), None, (height - 1) // tile_h)
    pixel_index = np.arange(height * width).reshape(height, width)
    lo, hi = boxes.lo[candidates], boxes.hi[candidates]
    for tile_row in range(0, (height + tile_h - 1) // tile_h):
        in_row = (row0 <= tile_row) & (row1 >= tile_row)
        for tile_col in range(0, (width + tile_w - 1) // tile_w):
            members = np.flatnonzero(in_row & (col0 <= tile_col) & (col1 >= tile_col))
            if members.size == 0:
                continue
            pixels = pixel_index[
                tile_row * tile_h : (tile_row + 1) * tile_h,
                tile_col * tile_w : (tile_col + 1) * tile_w,
            ].ravel()
            best, best_box = depth[pixels], box[pixels]
            tile_inv = inv_dir[pixels]
            for start in range(0, members.size, CHUNK):
                chunk = members[start : start + CHUNK]
                if z_min[chunk[0]] > best.max():
                    break  # every remaining box is farther than all the tile already sees
                t = _slab(origin, tile_inv, lo[chunk], hi[chunk])
                nearest = t.argmin(axis=1)
                t_best = t[np.arange(len(pixels)), nearest]
                closer = t_best < best
                best = np.where(closer, t_best, best)
                best_box = np.where(closer, candidates[chunk][nearest], best_box)
            depth[pixels], box[pixels] = best, best_box

    axis = np.full(height * width, -1, np.int64)
    hit = np.flatnonzero(box >= 0)
    if hit.size:
        lo_hit, hi_hit = boxes.lo[box[hit]], boxes.hi[box[hit]]
        t0 = (lo_hit - origin) * inv_dir[hit]
        t1 = (hi_hit - origin) * inv_dir[hit]
        axis[hit] = np.minimum(t0, t1).argmax(axis=1)
    return Hits(depth=depth, box=box, axis=axis), rays
