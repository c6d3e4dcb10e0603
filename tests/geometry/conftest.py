"""An analytic scene for geometry and loss tests: a tilted textured plane seen by pinhole cameras.

Every view is rendered exactly (ray-plane intersection, texture evaluated at the 3D point), so the
true depth and relative poses are known and warping can be checked against ground truth.
"""

from __future__ import annotations

import math

import pytest
import torch


def make_intrinsics(
    height: int, width: int, batch: int = 1, dtype: torch.dtype = torch.float64
) -> torch.Tensor:
    """(B, 3, 3) KITTI-like intrinsics (Monodepth2's normalised values) for an H x W image."""
    K = torch.tensor(
        [[0.58 * width, 0.0, 0.5 * width], [0.0, 1.92 * height, 0.5 * height], [0.0, 0.0, 1.0]],
        dtype=dtype,
    )
    return K.expand(batch, 3, 3).clone()


def make_transform(
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0),
    batch: int = 1,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """(B, 4, 4) rigid transform: rotation about y (yaw) then x (pitch), then translation."""
    yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
    rot_y = torch.tensor(
        [
            [math.cos(yaw), 0.0, math.sin(yaw)],
            [0.0, 1.0, 0.0],
            [-math.sin(yaw), 0.0, math.cos(yaw)],
        ],
        dtype=dtype,
    )
    rot_x = torch.tensor(
        [
            [1.0, 0.0, 0.0],
            [0.0, math.cos(pitch), -math.sin(pitch)],
            [0.0, math.sin(pitch), math.cos(pitch)],
        ],
        dtype=dtype,
    )
    T = torch.eye(4, dtype=dtype)
    T[:3, :3] = rot_x @ rot_y
    T[:3, 3] = torch.tensor(translation, dtype=dtype)
    return T.expand(batch, 4, 4).clone()


class PlaneScene:
    """The plane ``z = z0 + a x + b y`` in the reference (target) camera frame.

    Its texture is a smooth function of the 3D point (periods of about 1 m, roughly 10 px at
    the plane's 5-8 m depth), so bilinear resampling is accurate yet a pose error of a few pixels
    changes the image clearly.
    """

    normal = (-0.15, 0.35, 1.0)
    offset = 6.0
    # Per channel: (wave vector 1, phase 1, wave vector 2, phase 2) in rad/m and rad.
    waves = (
        ((5.0, 1.5, 0.8), 0.3, (-1.2, 4.5, 0.6), 1.1),
        ((3.5, -3.0, 0.5), 2.0, (4.2, 1.0, -0.7), 0.4),
        ((-2.5, 4.0, 0.9), 1.2, (1.5, -4.8, 0.3), 2.5),
    )

    def __init__(self, height: int = 32, width: int = 96, batch: int = 1, dtype=torch.float64):
        self.height, self.width, self.batch, self.dtype = height, width, batch, dtype
        self.K = make_intrinsics(height, width, batch, dtype)

    def texture(self, points: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) colours in [0.1, 0.9] of (B, H, W, 3) reference-frame points."""
        channels = []
        for k1, phase1, k2, phase2 in self.waves:
            k1, k2 = points.new_tensor(k1), points.new_tensor(k2)
            value = (
                0.5
                + 0.22 * torch.sin(points @ k1 + phase1)
                + 0.18 * torch.cos(points @ k2 + phase2)
            )
            channels.append(value)
        return torch.stack(channels, dim=1)

    def render(self, T_view_ref: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Image (B, 3, H, W) and z-depth (B, 1, H, W) seen by the camera ``T_view_ref``."""
        if T_view_ref is None:
            T_view_ref = torch.eye(4, dtype=self.dtype).expand(self.batch, 4, 4)
        v, u = torch.meshgrid(
            torch.arange(self.height, dtype=self.dtype),
            torch.arange(self.width, dtype=self.dtype),
            indexing="ij",
        )
        pixels = torch.stack([u, v, torch.ones_like(u)], dim=-1)  # (H, W, 3)
        rays = pixels @ torch.linalg.inv(self.K).transpose(-1, -2)[:, None]  # (B, H, W, 3), z = 1
        R, t = T_view_ref[:, :3, :3], T_view_ref[:, :3, 3]
        # A view-frame point lambda * r is R^T (lambda r - t) in the reference frame.
        rays_ref = rays @ R[:, None]  # rows are (R^T r)^T
        origin_ref = -(R.transpose(-1, -2) @ t[..., None])[..., 0]  # (B, 3)
        normal = torch.tensor(self.normal, dtype=self.dtype)
        lam = (self.offset - origin_ref @ normal)[:, None, None] / (rays_ref @ normal)
        if not bool((lam > 0).all()):
            raise ValueError("the plane is behind the camera for some pixels")
        points_ref = origin_ref[:, None, None] + lam[..., None] * rays_ref
        return self.texture(points_ref), lam.unsqueeze(1)


@pytest.fixture
def plane_scene():
    """The :class:`PlaneScene` class, to build scenes of any size and batch."""
    return PlaneScene


@pytest.fixture
def intrinsics():
    """The :func:`make_intrinsics` factory."""
    return make_intrinsics


@pytest.fixture
def rigid_transform():
    """The :func:`make_transform` factory."""
    return make_transform
