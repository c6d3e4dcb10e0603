"""The city of one scene: a street grid and the axis-aligned boxes standing in it.

City frame: x east, z north, y down (as a KITTI camera looking north), ground plane at y = 0, so
a box of height h spans y in [-h, 0]. Streets run along z at ``x_m[i]`` and along x at ``z_m[j]``
(their centre lines); block (i, j) lies between x streets i, i+1 and z streets j, j+1.

Blocks are generated one at a time from ``(seed, i, j)``, so a block looks the same whatever
extent of the city a scene needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continual_slam.synthetic.environments import FACADE_FAMILIES, EnvironmentSpec

# Materials of non-building boxes; building boxes use their facade family's index (0..4).
CAR_BODY, CAR_CABIN, POLE, TRUNK, FOLIAGE = 10, 11, 12, 13, 14

STREETS_PER_SIDE = 40  # street indices -40..40 along each axis: a city of a few kilometres
CORNER_CLEARANCE_M = 8.0  # no parked cars this close to an intersection (turning space)
CAR_LENGTH_M, CAR_WIDTH_M, CAR_HEIGHT_M = 4.3, 1.8, 1.5
PARKING_LANE_M = 2.0  # parked cars stand within this distance of the kerb
LANE_CLEARANCE_M = 0.8  # between the camera's path and a parked car


@dataclass
class StreetGrid:
    """Street centre lines and widths (metres); street index k sits at array index k + offset."""

    x_m: np.ndarray  # (S,) centres of streets running along z, increasing
    x_width_m: np.ndarray  # (S,)
    z_m: np.ndarray  # (S,) centres of streets running along x, increasing
    z_width_m: np.ndarray  # (S,)
    park: np.ndarray  # (S - 1, S - 1) bool, block (i, j) is a park
    offset: int  # array index of street index 0

    def node_xz(self, i: int, j: int) -> np.ndarray:
        """(2,) city (x, z) of intersection (i, j), in street indices."""
        return np.array([self.x_m[i + self.offset], self.z_m[j + self.offset]])

    def spacing(self, axis: int, k: int, step: int) -> float:
        """Distance from street k to street k + step (step = +-1) across ``axis`` (0: x, 1: z)."""
        centres = self.x_m if axis == 0 else self.z_m
        return float(abs(centres[k + step + self.offset] - centres[k + self.offset]))


@dataclass
class Boxes:
    """Axis-aligned boxes, one row each: lo / hi (N, 3) corners in the city frame (float32).

    material: (N,) facade family index or one of CAR_BODY..FOLIAGE; colour: (N, 3) albedo;
    bay_m / floor_m: (N,) window grid of facades; variant: (N,) in [0, 1) for texture variety.
    """

    lo: np.ndarray
    hi: np.ndarray
    material: np.ndarray
    colour: np.ndarray
    bay_m: np.ndarray
    floor_m: np.ndarray
    variant: np.ndarray

    def __len__(self) -> int:
        return len(self.lo)

    def contains(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """(P,) bool: point (P, 3) lies inside some box grown by ``margin_m``."""
        inside = (points[:, None] >= self.lo[None] - margin_m) & (
            points[:, None] <= self.hi[None] + margin_m
        )
        return inside.all(axis=-1).any(axis=-1)


@dataclass
class CityLayout:
    """The streets of a city and the boxes standing in it."""

    grid: StreetGrid
    boxes: Boxes


def lane_offset(env: EnvironmentSpec) -> float:
    """Distance of the driving line from the centre line: clear of parked cars on every street."""
    narrowest = env.street_width_m[0]
    return min(narrowest / 4.0, narrowest / 2.0 - PARKING_LANE_M - LANE_CLEARANCE_M)


def generate_grid(env: EnvironmentSpec, seed: int) -> StreetGrid:
    rng = np.random.default_rng([seed, 0])
    count = 2 * STREETS_PER_SIDE + 1

    def centres() -> tuple[np.ndarray, np.ndarray]:
        widths = rng.uniform(*env.street_width_m, size=count)
        blocks = rng.uniform(*env.block_length_m, size=count - 1)
        steps = blocks + 0.5 * (widths[1:] + widths[:-1])
        positions = np.concatenate([[0.0], np.cumsum(steps)])
        return positions - positions[STREETS_PER_SIDE], widths

    x_m, x_width = centres()
    z_m, z_width = centres()
    park = rng.random((count - 1, count - 1)) < env.park_probability
    return StreetGrid(x_m, x_width, z_m, z_width, park, STREETS_PER_SIDE)


class _BoxList:
    """Boxes collected one by one, turned into the Boxes arrays at the end."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def add(self, lo, hi, material, colour, bay=3.0, floor=3.0, variant=0.0) -> None:
        self.rows.append((lo, hi, material, colour, bay, floor, variant))

    def to_boxes(self) -> Boxes:
        if not self.rows:
            empty = np.zeros((0, 3), np.float32)
            scalar = np.zeros(0, np.float32)
            return Boxes(empty, empty, np.zeros(0, np.int16), empty, scalar, scalar, scalar)
        lo, hi, material, colour, bay, floor, variant = zip(*self.rows, strict=True)
        return Boxes(
            lo=np.asarray(lo, np.float32),
            hi=np.asarray(hi, np.float32),
            material=np.asarray(material, np.int16),
            colour=np.clip(np.asarray(colour, np.float32), 0.0, 1.0),
            bay_m=np.asarray(bay, np.float32),
            floor_m=np.asarray(floor, np.float32),
            variant=np.asarray(variant, np.float32),
        )


def _jitter(rng: np.random.Generator, colour, amount: float) -> np.ndarray:
    return np.asarray(colour) * (1.0 + rng.uniform(-amount, amount)) + rng.uniform(
        -amount / 2, amount / 2, size=3
    )


def _box(
    along: tuple[float, float], across: tuple[float, float], y: tuple[float, float], axis: int
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """lo, hi of a box given its extent along a row (axis 0: x, 1: z), across it, and in y."""
    (a0, a1), (c0, c1) = sorted(along), sorted(across)
    if axis == 0:
        return (a0, y[0], c0), (a1, y[1], c1)
    return (c0, y[0], a0), (c1, y[1], a1)


def _building_row(
    out: _BoxList,
    rng: np.random.Generator,
    env: EnvironmentSpec,
    axis: int,
    span: tuple[float, float],
    facade: float,
    inward: float,
    max_depth: float,
) -> None:
    """Buildings along a row parallel to ``axis``; facades at ``facade``, backs towards inward."""
    start, end = span
    position = start
    min_width = env.building_width_m[0]
    while end - position >= 0.5 * min_width:
        if position > start and rng.random() < env.gap_probability:
            position += rng.uniform(2.0, 6.0)
            continue
        width = rng.uniform(*env.building_width_m)
        if end - position - width < 0.5 * min_width:
            width = end - position  # close the row instead of leaving a sliver
        setback = rng.uniform(*env.setback_m)
        depth = min(rng.uniform(*env.building_depth_m), max_depth - setback)
        if depth < 3.0:
            return
        front = facade + inward * setback
        family = FACADE_FAMILIES.index(env.facade_families[rng.integers(len(env.facade_families))])
        colour = _jitter(rng, env.facade_colours[rng.integers(len(env.facade_colours))], 0.06)
        glass = FACADE_FAMILIES[family] == "glass"
        lo, hi = _box(
            (position, position + width),
            (front, front + inward * depth),
            (-rng.uniform(*env.building_height_m), 0.0),
            axis,
        )
        out.add(
            lo,
            hi,
            family,
            colour,
            bay=rng.uniform(1.4, 1.8) if glass else rng.uniform(2.4, 3.6),
            floor=rng.uniform(3.4, 3.9) if glass else rng.uniform(2.8, 3.5),
            variant=rng.random(),
        )
        position += width


def _tree(out: _BoxList, rng: np.random.Generator, env: EnvironmentSpec, x: float, z: float):
    trunk = rng.uniform(0.3, 0.45) / 2
    crown_base = rng.uniform(2.0, 2.8)
    crown = rng.uniform(1.2, 1.9)
    out.add(
        (x - trunk, -crown_base - 0.3, z - trunk),
        (x + trunk, 0.0, z + trunk),
        TRUNK,
        (0.36, 0.27, 0.19),
        variant=rng.random(),
    )
    colour = _jitter(rng, env.foliage_colour, 0.15)
    out.add(
        (x - crown, -crown_base - 2 * crown * rng.uniform(0.9, 1.3), z - crown),
        (x + crown, -crown_base, z + crown),
        FOLIAGE,
        colour,
        variant=rng.random(),
    )


def _kerb_clutter(
    out: _BoxList,
    rng: np.random.Generator,
    env: EnvironmentSpec,
    axis: int,
    span: tuple[float, float],
    kerb: float,
    outward: float,
) -> None:
    """Parked cars in the street beside a kerb, trees and poles on the sidewalk behind it."""
    start, end = span[0] + CORNER_CLEARANCE_M, span[1] - CORNER_CLEARANCE_M
    if end - start < CAR_LENGTH_M:
        return
    cars_mean_gap = 100.0 / max(env.parked_cars_per_100m, 1e-6)
    position = start + rng.exponential(cars_mean_gap / 2)
    while env.parked_cars_per_100m > 0 and position + CAR_LENGTH_M <= end:
        near = kerb + outward * rng.uniform(0.1, 0.2)
        colour = _jitter(rng, env.car_colours[rng.integers(len(env.car_colours))], 0.05)
        body = _box(
            (position, position + CAR_LENGTH_M),
            (near, near + outward * CAR_WIDTH_M),
            (-0.95, 0.0),
            axis,
        )
        out.add(*body, CAR_BODY, colour, variant=rng.random())
        inset = 0.12
        cabin = _box(
            (position + 1.1, position + CAR_LENGTH_M - 0.9),
            (near + outward * inset, near + outward * (CAR_WIDTH_M - inset)),
            (-CAR_HEIGHT_M, -0.95),
            axis,
        )
        out.add(*cabin, CAR_CABIN, colour, variant=rng.random())
        position += CAR_LENGTH_M + 0.8 + rng.exponential(cars_mean_gap)
    sidewalk = kerb - outward * 1.0
    if env.trees_per_100m > 0:
        mean_gap = 100.0 / env.trees_per_100m
        position = start + rng.exponential(mean_gap)
        while position < end:
            x, z = (position, sidewalk) if axis == 0 else (sidewalk, position)
            _tree(out, rng, env, x, z)
            position += rng.uniform(0.6, 1.4) * mean_gap
    pole = kerb - outward * 0.45
    position = start + rng.uniform(0, env.pole_spacing_m)
    while position < end:
        lo, hi = _box(
            (position - 0.11, position + 0.11), (pole - 0.11, pole + 0.11), (-6.5, 0.0), axis
        )
        out.add(lo, hi, POLE, (0.42, 0.43, 0.45))
        position += env.pole_spacing_m


def _block(out: _BoxList, env: EnvironmentSpec, grid: StreetGrid, seed: int, i: int, j: int):
    """Buildings (or a park) and kerb clutter of block (i, j), in street indices."""
    rng = np.random.default_rng([seed, 1, i + 10_000, j + 10_000])
    a, b = i + grid.offset, j + grid.offset
    x0 = grid.x_m[a] + grid.x_width_m[a] / 2  # kerb lines of the block
    x1 = grid.x_m[a + 1] - grid.x_width_m[a + 1] / 2
    z0 = grid.z_m[b] + grid.z_width_m[b] / 2
    z1 = grid.z_m[b + 1] - grid.z_width_m[b + 1] / 2
    for axis, span, kerb, outward in (
        (0, (x0, x1), z0, -1.0),
        (0, (x0, x1), z1, 1.0),
        (1, (z0, z1), x0, -1.0),
        (1, (z0, z1), x1, 1.0),
    ):
        _kerb_clutter(out, rng, env, axis, span, kerb, outward)
    inset = env.sidewalk_width_m
    fx0, fx1, fz0, fz1 = x0 + inset, x1 - inset, z0 + inset, z1 - inset
    if grid.park[a, b]:
        count = int((fx1 - fx0) * (fz1 - fz0) / 150.0)
        for x, z in zip(
            rng.uniform(fx0 + 2, fx1 - 2, count), rng.uniform(fz0 + 2, fz1 - 2, count), strict=True
        ):
            _tree(out, rng, env, x, z)
        return
    # Rows facing the z streets span the block; rows facing the x streets fit between them,
    # so no two buildings share a wall plane (coplanar faces would flicker between views).
    max_depth_z = 0.5 * (fz1 - fz0) - 1.0
    row_z = min(env.setback_m[1] + env.building_depth_m[1], max_depth_z)
    _building_row(out, rng, env, 0, (fx0, fx1), fz0, 1.0, row_z)
    _building_row(out, rng, env, 0, (fx0, fx1), fz1, -1.0, row_z)
    max_depth_x = 0.5 * (fx1 - fx0) - 1.0
    span_z = (fz0 + row_z + 1.0, fz1 - row_z - 1.0)
    if span_z[1] - span_z[0] > env.building_width_m[0]:
        _building_row(out, rng, env, 1, span_z, fx0, 1.0, max_depth_x)
        _building_row(out, rng, env, 1, span_z, fx1, -1.0, max_depth_x)


def generate_layout(
    env: EnvironmentSpec, seed: int, block_range: tuple[int, int, int, int]
) -> CityLayout:
    """The city of a scene, with blocks i in [i0, i1) and j in [j0, j1) built (street indices)."""
    grid = generate_grid(env, seed)
    i0, i1, j0, j1 = block_range
    limit = STREETS_PER_SIDE
    if not (-limit <= i0 < i1 <= limit and -limit <= j0 < j1 <= limit):
        raise ValueError(f"block range {block_range} leaves the city of +-{limit} streets")
    out = _BoxList()
    for i in range(i0, i1):
        for j in range(j0, j1):
            _block(out, env, grid, seed, i, j)
    return CityLayout(grid=grid, boxes=out.to_boxes())
