"""Rendering one frame: ray casting, shading, then the camera's response (exposure, white
balance, gamma, saturation, vignetting, sensor noise)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continual_slam.synthetic.environments import EnvironmentSpec
from continual_slam.synthetic.layout import CityLayout
from continual_slam.synthetic.raycast import cast
from continual_slam.synthetic.shading import shade

MAX_DISTANCE_M = 500.0  # boxes farther than this are not drawn (the haze hides them)
LUMA = np.array([0.299, 0.587, 0.114], np.float32)


@dataclass
class RenderedFrame:
    """rgb: (H, W, 3) float32 in [0, 1]; depth_m: (H, W) float32 z-depth, inf where sky."""

    rgb: np.ndarray
    depth_m: np.ndarray


def camera_response(
    radiance: np.ndarray, env: EnvironmentSpec, rng: np.random.Generator | None
) -> np.ndarray:
    """(H, W, 3) image in [0, 1] from scene radiance (H, W, 3); rng draws the sensor noise."""
    height, width, _ = radiance.shape
    colour = radiance * np.float32(env.exposure) * np.asarray(env.white_balance, np.float32)
    colour = np.clip(colour, 0.0, 1.0) ** np.float32(1.0 / env.gamma)
    luma = colour @ LUMA
    colour = luma[..., None] + np.float32(env.saturation) * (colour - luma[..., None])
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    radius2 = ((u - (width - 1) / 2) ** 2 + (v - (height - 1) / 2) ** 2) / (
        ((width - 1) / 2) ** 2 + ((height - 1) / 2) ** 2
    )
    colour = colour * (1.0 - np.float32(env.vignetting) * radius2)[..., None]
    if rng is not None and env.noise_std > 0:
        colour = colour + rng.normal(0.0, env.noise_std, colour.shape).astype(np.float32)
    return np.clip(colour, 0.0, 1.0).astype(np.float32)


class Renderer:
    """Renders a city for one camera (intrinsics K (3, 3) at height x width)."""

    def __init__(
        self, layout: CityLayout, env: EnvironmentSpec, K: np.ndarray, height: int, width: int
    ) -> None:
        self.layout, self.env = layout, env
        self.K = np.asarray(K, np.float64)
        self.height, self.width = height, width
        self.pixel_angle = float(1.0 / np.sqrt(self.K[0, 0] * self.K[1, 1]))

    def render(self, T_city_cam: np.ndarray, noise_seed: int | None = None) -> RenderedFrame:
        """The view of camera-to-city pose T_city_cam (4, 4); noise_seed None: no sensor noise."""
        hits, rays = cast(
            self.layout.boxes, T_city_cam, self.K, self.height, self.width, MAX_DISTANCE_M
        )
        origin = T_city_cam[:3, 3].astype(np.float32)
        radiance = shade(hits, rays, origin, self.layout, self.env, self.pixel_angle)
        rng = None if noise_seed is None else np.random.default_rng(noise_seed)
        rgb = camera_response(radiance.reshape(self.height, self.width, 3), self.env, rng)
        return RenderedFrame(rgb=rgb, depth_m=hits.depth.reshape(self.height, self.width))
