"""Surface appearance: procedural albedo of the ground and of every box material, sun and sky
light, and haze. Albedo is a function of the world point only; lighting depends on the surface
normal and the environment's fixed sun, so it is the same from every view too.
"""

from __future__ import annotations

import math

import numpy as np

from continual_slam.synthetic.environments import FACADE_FAMILIES, EnvironmentSpec
from continual_slam.synthetic.layout import (
    CAR_BODY,
    CAR_CABIN,
    FOLIAGE,
    POLE,
    TRUNK,
    Boxes,
    CityLayout,
    StreetGrid,
)
from continual_slam.synthetic.procedural import (
    band_limit,
    box_window,
    fractal_noise,
    hash_unit,
    pulse_train,
)
from continual_slam.synthetic.raycast import Hits

BRICK, CONCRETE, GLASS, SIDING = (
    FACADE_FAMILIES.index(n) for n in ("brick", "concrete", "glass", "siding")
)
ROOF_COLOUR = np.array([0.34, 0.33, 0.32], np.float32)
TYRE_COLOUR = np.array([0.07, 0.07, 0.08], np.float32)
CAR_GLASS_COLOUR = np.array([0.10, 0.12, 0.14], np.float32)
FRAME_COLOUR = np.array([0.88, 0.87, 0.84], np.float32)


def _f32(colour) -> np.ndarray:
    return np.asarray(colour, np.float32)


def _band(x: np.ndarray, low: float, high: float, width: np.ndarray) -> np.ndarray:
    """Box-filtered indicator of low <= x < high (a single band, not periodic)."""
    width = np.maximum(width, np.float32(1e-3))
    overlap = np.minimum(x + 0.5 * width, high) - np.maximum(x - 0.5 * width, low)
    return np.clip(overlap / width, 0.0, 1.0)


def _mix(a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> np.ndarray:
    return a + (b - a) * weight[:, None]


def _nearest_street(coord: np.ndarray, centres: np.ndarray, widths: np.ndarray):
    """Signed offset from the nearest street centre line and that street's width."""
    right = np.clip(np.searchsorted(centres, coord), 1, len(centres) - 1)
    left = right - 1
    nearest = np.where(coord - centres[left] < centres[right] - coord, left, right)
    return coord - centres[nearest], widths[nearest]


def ground_albedo(
    x: np.ndarray, z: np.ndarray, footprint: np.ndarray, grid: StreetGrid, env: EnvironmentSpec
) -> np.ndarray:
    """(n, 3) albedo of ground points (x, z): roads with markings, sidewalks, lots and parks."""
    off_x, width_x = _nearest_street(x, grid.x_m, grid.x_width_m)  # streets running along z
    off_z, width_z = _nearest_street(z, grid.z_m, grid.z_width_m)  # streets running along x
    in_x, in_z = np.abs(off_x) < width_x / 2, np.abs(off_z) < width_z / 2
    fine = fractal_noise(x, z, footprint, 0.8, 4, 11)
    coarse = fractal_noise(x, z, footprint, 9.0, 1, 12)

    road = _f32(env.road_colour) * (1 + 0.6 * fine + 0.3 * coarse)[:, None]
    dash_z = _band(off_x, -0.07, 0.07, footprint) * pulse_train(z / 9.0, 0.0, 0.4, footprint / 9)
    dash_x = _band(off_z, -0.07, 0.07, footprint) * pulse_train(x / 9.0, 0.0, 0.4, footprint / 9)
    marking = np.where(in_x & ~in_z, dash_z, 0.0) + np.where(in_z & ~in_x, dash_x, 0.0)
    if env.crosswalks:
        gap_z = np.abs(off_z) - width_z / 2  # distance beyond the crossing street's kerb
        gap_x = np.abs(off_x) - width_x / 2
        stripes_z = pulse_train(off_x / 1.0, 0.0, 0.5, footprint) * _band(
            gap_z, 1.0, 4.0, footprint
        )
        stripes_x = pulse_train(off_z / 1.0, 0.0, 0.5, footprint) * _band(
            gap_x, 1.0, 4.0, footprint
        )
        marking = marking + np.where(in_x & ~in_z, stripes_z, 0.0)
        marking = marking + np.where(in_z & ~in_x, stripes_x, 0.0)
    road = _mix(road, _f32(env.marking_colour), 0.9 * np.clip(marking, 0.0, 1.0))

    kerb_distance = np.minimum(np.abs(off_x) - width_x / 2, np.abs(off_z) - width_z / 2)
    pavers = box_window(
        x / 0.5, z / 0.5, (0.08, 1.0), (0.08, 1.0), footprint / 0.5, footprint / 0.5
    )
    sidewalk = _f32(env.sidewalk_colour) * (0.9 + 0.12 * pavers + 0.25 * fine)[:, None]
    sidewalk = np.where((kerb_distance < 0.25)[:, None], sidewalk * 1.18, sidewalk)
    block_i = np.clip(np.searchsorted(grid.x_m, x) - 1, 0, grid.park.shape[0] - 1)
    block_j = np.clip(np.searchsorted(grid.z_m, z) - 1, 0, grid.park.shape[1] - 1)
    lot_colour = np.where(
        grid.park[block_i, block_j][:, None], _f32(env.foliage_colour) * 1.5, _f32(env.lot_colour)
    )
    lot = (
        lot_colour * (1 + 0.45 * fractal_noise(x, z, footprint, 0.7, 3, 13) + 0.3 * coarse)[:, None]
    )
    off_road = np.where((kerb_distance < env.sidewalk_width_m)[:, None], sidewalk, lot)
    return np.where((in_x | in_z)[:, None], road, off_road)


def _facade_albedo(
    family: int,
    along: np.ndarray,
    up: np.ndarray,
    length: np.ndarray,
    footprint: np.ndarray,
    base: np.ndarray,
    bay: np.ndarray,
    floor: np.ndarray,
    seed: np.ndarray,
    env: EnvironmentSpec,
) -> np.ndarray:
    """(n, 3) albedo of facade points: along / up are metres from the facade's left / bottom."""
    bays = np.maximum(np.floor(length / bay), 1.0)
    bay = length / bays  # a whole number of window bays fits each facade
    u, v = along / bay, up / floor
    fu, fv = footprint / bay, footprint / floor
    cell = hash_unit(np.floor(u).astype(np.int64), np.floor(v).astype(np.int64), seed)
    variation = (cell - 0.5) * band_limit(footprint, bay)
    window = _f32(env.window_colour) * (1 + 0.6 * variation)[:, None]
    if family == GLASS:
        panes = box_window(u, v, (0.06, 0.94), (0.08, 0.80), fu, fv)
        glass = base * (0.8 + 0.5 * variation)[:, None]
        spandrel = base * 0.55 + 0.35
        glass = _mix(spandrel, glass, panes)
        return glass
    wall = base
    if family == BRICK:
        courses = pulse_train(up / 0.25, 0.0, 0.85, footprint / 0.25)
        wall = base * (0.8 + 0.2 * courses)[:, None]
    elif family == SIDING:
        planks = pulse_train(up / 0.22, 0.0, 0.88, footprint / 0.22)
        wall = base * (0.9 + 0.1 * planks)[:, None]
    elif family == CONCRETE:
        joints = pulse_train(along / 3.0, 0.0, 0.96, footprint / 3.0) * pulse_train(
            v, 0.0, 0.96, fv
        )
        wall = base * (0.85 + 0.15 * joints)[:, None]
        ribbon = box_window(u, v, (0.0, 1.0), (0.35, 0.75), fu, fv)
        return _mix(wall, window, ribbon)
    frame = box_window(u, v, (0.25, 0.75), (0.27, 0.80), fu, fv)
    glazing = box_window(u, v, (0.29, 0.71), (0.31, 0.76), fu, fv)
    wall = _mix(wall, FRAME_COLOUR, frame)
    return _mix(wall, window, glazing)


def box_albedo(
    points: np.ndarray,
    box: np.ndarray,
    axis: np.ndarray,
    footprint: np.ndarray,
    boxes: Boxes,
    env: EnvironmentSpec,
) -> np.ndarray:
    """(n, 3) albedo of points (n, 3) on the faces (axis) of boxes (indices)."""
    material = boxes.material[box]
    colour = boxes.colour[box]
    seed = (boxes.variant[box] * 1e6).astype(np.int64)
    # Facade coordinates: along the face horizontally (z on x-faces, x on z-faces) and up.
    horizontal = np.where(axis == 0, 2, 0)
    index = np.arange(len(box))
    along = points[index, horizontal] - boxes.lo[box, horizontal]
    length = boxes.hi[box, horizontal] - boxes.lo[box, horizontal]
    up = -points[:, 1]
    roof = axis == 1
    texture = fractal_noise(
        np.where(roof, points[:, 0], along),
        np.where(roof, points[:, 2], up),
        footprint,
        1.0,
        4,
        seed,
    )
    base = colour * (1 + 0.45 * texture)[:, None]
    albedo = base.copy()
    for family in range(len(FACADE_FAMILIES)):
        mask = (material == family) & ~roof
        if mask.any():
            albedo[mask] = _facade_albedo(
                family,
                along[mask],
                up[mask],
                length[mask],
                footprint[mask],
                base[mask],
                boxes.bay_m[box[mask]],
                boxes.floor_m[box[mask]],
                seed[mask],
                env,
            )
    building_roof = roof & (material < len(FACADE_FAMILIES))
    albedo[building_roof] = ROOF_COLOUR * (1 + 0.3 * texture[building_roof])[:, None]
    tyres = (material == CAR_BODY) & ~roof
    albedo[tyres] = _mix(albedo[tyres], TYRE_COLOUR, _band(up[tyres], -1.0, 0.32, footprint[tyres]))
    cabin_side = (material == CAR_CABIN) & ~roof
    albedo[cabin_side] = CAR_GLASS_COLOUR * (1 + 0.3 * texture[cabin_side])[:, None]
    albedo[material == POLE] = _f32((0.42, 0.43, 0.45))
    foliage = material == FOLIAGE
    albedo[foliage] = colour[foliage] * (0.7 + 0.9 * texture[foliage])[:, None]
    trunk = material == TRUNK
    albedo[trunk] = colour[trunk] * (1 + 0.4 * texture[trunk])[:, None]
    return np.clip(albedo, 0.0, 1.0)


def sun_direction(env: EnvironmentSpec) -> np.ndarray:
    """(3,) unit vector towards the sun in the city frame (y down)."""
    azimuth, elevation = math.radians(env.sun_azimuth_deg), math.radians(env.sun_elevation_deg)
    return np.array(
        [
            math.cos(elevation) * math.sin(azimuth),
            -math.sin(elevation),
            math.cos(elevation) * math.cos(azimuth),
        ],
        np.float32,
    )


def sky_radiance(directions: np.ndarray, env: EnvironmentSpec) -> np.ndarray:
    """(n, 3) sky seen along unit directions (n, 3): horizon-to-zenith gradient and sun glow."""
    elevation = np.clip(-directions[:, 1], 0.0, 1.0)
    sky = _mix(_f32(env.sky_horizon_colour), _f32(env.sky_zenith_colour), np.sqrt(elevation))
    glow = np.maximum(directions @ sun_direction(env), 0.0) ** 48
    return sky + (0.6 * env.sun_intensity * glow)[:, None] * _f32(env.sun_colour)


def shade(
    hits: Hits,
    rays: np.ndarray,
    origin: np.ndarray,
    layout: CityLayout,
    env: EnvironmentSpec,
    pixel_angle: float,
) -> np.ndarray:
    """(P, 3) scene radiance per pixel, before the camera's exposure."""
    norm = np.linalg.norm(rays, axis=1)
    directions = rays / norm[:, None]
    distance = hits.depth * norm
    radiance = np.empty((len(rays), 3), np.float32)
    sky = ~np.isfinite(hits.depth)
    radiance[sky] = sky_radiance(directions[sky], env)

    solid = np.flatnonzero(~sky)
    points = origin[None] + hits.depth[solid, None] * rays[solid]
    axis = np.where(hits.box[solid] >= 0, hits.axis[solid], 1)  # the ground is an up face
    facing = np.abs(directions[solid, axis])
    footprint = (distance[solid] * pixel_angle / np.maximum(facing, 0.2)).astype(np.float32)
    albedo = np.empty((len(solid), 3), np.float32)
    ground = hits.box[solid] < 0
    albedo[ground] = ground_albedo(
        points[ground, 0], points[ground, 2], footprint[ground], layout.grid, env
    )
    on_box = ~ground
    albedo[on_box] = box_albedo(
        points[on_box],
        hits.box[solid][on_box],
        axis[on_box],
        footprint[on_box],
        layout.boxes,
        env,
    )
    # Face normals point against the ray along the hit axis (the ground's is up, -y).
    normals = np.zeros((len(solid), 3), np.float32)
    normals[np.arange(len(solid)), axis] = -np.sign(rays[solid, axis])
    sun = np.maximum(normals @ sun_direction(env), 0.0)
    sky_light = np.where(axis == 1, 1.0, 0.75)  # walls see half the sky
    light = (env.ambient_intensity * sky_light)[:, None] * _f32(env.ambient_colour) + (
        env.sun_intensity * sun
    )[:, None] * _f32(env.sun_colour)
    colour = albedo * light
    if math.isfinite(env.haze_distance_m):
        haze = 1.0 - np.exp(-distance[solid] / env.haze_distance_m)
        colour = _mix(colour, _f32(env.sky_horizon_colour), haze.astype(np.float32))
    radiance[solid] = colour
    return radiance
