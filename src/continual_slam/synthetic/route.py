"""Routes on the street graph and the smooth driving path along them.

The street graph's nodes are intersections (i, j) of the grid, its edges the blocks' sides. A route
is a polyline through intersections; the path follows it in the driving lane (offset to the
right, or to the left where traffic drives on the left) and rounds every turn with a circular
arc. Headings are angles psi from north (+z) towards east (+x): direction (sin psi, cos psi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continual_slam.synthetic.layout import STREETS_PER_SIDE, StreetGrid

# Grid steps (di, dj) of the headings north, east, south, west: +1 is a right turn.
STEPS = ((0, 1), (1, 0), (0, -1), (-1, 0))
START_FRACTION = 0.3  # a route starts this far along its first block, not at an intersection
SEARCH_RADIUS = 6  # loops go round the smallest block this many streets around the origin
SAMPLE_SPACING_M = 0.05
# An open route turns at the latest at its second intersection, later at the fourth in a row,
# so even a short scene has a turn.
FIRST_TURN_BY_NODE, MAX_STRAIGHT_NODES = 1, 3


@dataclass
class Route:
    """Centre-line waypoints (K, 2) in city (x, z): the start, intersections passed, the end.

    nodes: the intersections of waypoints[1:]; lap_length_m: centre-line length of one lap of a
    loop route (the start is passed again after it), None for an open route.
    """

    waypoints_xz: np.ndarray
    nodes: list[tuple[int, int]]
    lap_length_m: float | None


def _walk(
    grid: StreetGrid, start: tuple[int, int], headings: list[int]
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Waypoints of a walk from START_FRACTION along start's first edge, one heading per edge."""
    limit = STREETS_PER_SIDE - 6
    nodes, node = [], start
    for heading in headings:
        di, dj = STEPS[heading]
        node = (node[0] + di, node[1] + dj)
        if max(abs(node[0]), abs(node[1])) > limit:
            raise ValueError("route leaves the generated city; ask for fewer frames")
        nodes.append(node)
    first = grid.node_xz(*start)
    start_xz = first + START_FRACTION * (grid.node_xz(*nodes[0]) - first)
    return np.stack([start_xz] + [grid.node_xz(*n) for n in nodes]), nodes


def open_route(
    grid: StreetGrid, rng: np.random.Generator, length_m: float, turn_probability: float
) -> Route:
    """A staircase drive: it alternates between two perpendicular headings, so it never returns
    to a place it has seen (scenes without a loop must not close one by accident). It starts
    near the city's corner opposite its headings, so it has the whole city to cross."""
    primary = int(rng.integers(4))
    pair = (primary, (primary + (1 if rng.random() < 0.5 else -1)) % 4)
    corner = STREETS_PER_SIDE - 12
    start = (
        -corner * (STEPS[pair[0]][0] + STEPS[pair[1]][0]),
        -corner * (STEPS[pair[0]][1] + STEPS[pair[1]][1]),
    )
    headings, current, node, travelled, straight, turned = [], 0, start, 0.0, 0, False
    while travelled < length_m + 100.0:
        limit = MAX_STRAIGHT_NODES if turned else FIRST_TURN_BY_NODE
        if headings and (rng.random() < turn_probability or straight >= limit):
            current, straight, turned = 1 - current, 0, True
        elif headings:
            straight += 1
        heading = pair[current]
        axis = 0 if STEPS[heading][0] else 1
        travelled += grid.spacing(axis, node[axis], STEPS[heading][axis])
        node = (node[0] + STEPS[heading][0], node[1] + STEPS[heading][1])
        headings.append(heading)
    waypoints, nodes = _walk(grid, start, headings)
    return Route(waypoints, nodes, lap_length_m=None)


def _smallest_block(grid: StreetGrid) -> tuple[int, int]:
    """South-west corner (i, j) of the block with the shortest perimeter near the origin."""
    best, best_perimeter = (0, 0), np.inf
    for i in range(-SEARCH_RADIUS, SEARCH_RADIUS):
        for j in range(-SEARCH_RADIUS, SEARCH_RADIUS):
            perimeter = grid.spacing(0, i, 1) + grid.spacing(1, j, 1)
            if perimeter < best_perimeter:
                best, best_perimeter = (i, j), perimeter
    return best


def loop_route(grid: StreetGrid, rng: np.random.Generator, length_m: float) -> Route:
    """Laps round the smallest block near the origin, ``length_m`` long in all; the start is
    revisited after every lap (the smallest block makes the first revisit come soonest)."""
    i, j = _smallest_block(grid)
    corners = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)]  # clockwise seen from above
    if rng.random() < 0.5:
        corners = corners[:1] + corners[1:][::-1]
    lap_xz = np.stack([grid.node_xz(*c) for c in corners + corners[:1]])
    lap_length = float(np.linalg.norm(np.diff(lap_xz, axis=0), axis=1).sum())
    laps = int(np.ceil((length_m + 50.0) / lap_length)) + 1
    headings = []
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        headings.append(STEPS.index((b[0] - a[0], b[1] - a[1])))
    waypoints, nodes = _walk(grid, corners[0], headings * laps)
    return Route(waypoints, nodes, lap_length_m=lap_length)


@dataclass
class DrivingPath:
    """The path sampled every SAMPLE_SPACING_M: arc length s (M,), position (M, 2) city (x, z),
    heading psi (M,) in radians (unwrapped), signed curvature (M,) in 1/m (positive turning
    right). node_s_m: (K - 1,) arc length at which the path passes each route node."""

    s_m: np.ndarray
    xz_m: np.ndarray
    heading_rad: np.ndarray
    curvature: np.ndarray
    node_s_m: np.ndarray

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def at(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (N, 2) and heading (N,) at arc lengths s_m (N,), linearly interpolated."""
        x = np.interp(s_m, self.s_m, self.xz_m[:, 0])
        z = np.interp(s_m, self.s_m, self.xz_m[:, 1])
        return np.stack([x, z], -1), np.interp(s_m, self.s_m, self.heading_rad)


def _right(direction: np.ndarray) -> np.ndarray:
    """The right-hand normal of a direction (x, z) seen from above (y down)."""
    return np.array([direction[1], -direction[0]])


def build_path(
    waypoints_xz: np.ndarray, lane_offset_m: float, turn_radius_m: float, drive_on_left: bool
) -> DrivingPath:
    """The lane-offset path along the waypoints with turns rounded to ``turn_radius_m``."""
    side = -1.0 if drive_on_left else 1.0
    directions = np.diff(waypoints_xz, axis=0)
    lengths = np.linalg.norm(directions, axis=1)
    directions = directions / lengths[:, None]
    normals = np.stack([side * _right(d) for d in directions])
    vertices = [waypoints_xz[0] + lane_offset_m * normals[0]]
    for k in range(1, len(waypoints_xz) - 1):
        bend = 1.0 + float(directions[k - 1] @ directions[k])
        vertices.append(waypoints_xz[k] + lane_offset_m * (normals[k - 1] + normals[k]) / bend)
    vertices.append(waypoints_xz[-1] + lane_offset_m * normals[-1])

    # Pieces: ("line", p0, direction, length) or ("arc", p0, psi0, sign, angle).
    pieces: list[tuple] = []
    node_s: list[float] = []
    cursor, travelled = vertices[0], 0.0

    def line_to(point: np.ndarray, direction: np.ndarray) -> None:
        nonlocal cursor, travelled
        length = float(np.linalg.norm(point - cursor))
        pieces.append(("line", cursor, direction, length))
        cursor, travelled = point, travelled + length

    for k in range(1, len(vertices) - 1):
        d_in, d_out = directions[k - 1], directions[k]
        cross = d_in[0] * d_out[1] - d_in[1] * d_out[0]
        if abs(cross) < 1e-9:  # straight through the intersection
            node_s.append(travelled + float(np.linalg.norm(vertices[k] - cursor)))
            continue
        angle = float(np.arccos(np.clip(d_in @ d_out, -1.0, 1.0)))
        tangent = turn_radius_m * np.tan(angle / 2)
        line_to(vertices[k] - tangent * d_in, d_in)
        sign = 1.0 if cross < 0 else -1.0  # a right turn turns psi clockwise, i.e. increases it
        psi0 = float(np.arctan2(d_in[0], d_in[1]))
        pieces.append(("arc", cursor, psi0, sign, angle))
        node_s.append(travelled + 0.5 * turn_radius_m * angle)
        travelled += turn_radius_m * angle
        cursor = vertices[k] + tangent * d_out
    line_to(vertices[-1], directions[-1])
    node_s.append(travelled)

    s = np.arange(0.0, travelled, SAMPLE_SPACING_M)
    s = np.append(s, travelled) if travelled - s[-1] > 1e-9 else s
    xz = np.zeros((len(s), 2))
    heading = np.zeros(len(s))
    curvature = np.zeros(len(s))
    start = 0.0
    for piece in pieces:
        if piece[0] == "line":
            _, p0, direction, length = piece
            end = start + length
        else:
            _, p0, psi0, sign, angle = piece
            end = start + turn_radius_m * angle
        mask = (s >= start) & (s <= end)
        local = s[mask] - start
        if piece[0] == "line":
            xz[mask] = p0 + local[:, None] * direction
            heading[mask] = np.arctan2(direction[0], direction[1])
        else:
            psi = psi0 + sign * local / turn_radius_m
            centre = p0 + sign * turn_radius_m * np.array([np.cos(psi0), -np.sin(psi0)])
            xz[mask] = centre - sign * turn_radius_m * np.stack([np.cos(psi), -np.sin(psi)], -1)
            heading[mask] = psi
            curvature[mask] = sign / turn_radius_m
        start = end
    return DrivingPath(s, xz, np.unwrap(heading), curvature, np.asarray(node_s))
