"""Dense coloured point map: keyframe depth back-projected along the (optimised) trajectory.

Each keyframe's points are kept in its own camera frame, so the map follows the pose graph when
it is re-optimised; they are placed in the world only on export. Memory stays bounded: a
keyframe's cloud is voxel-downsampled when it arrives, and when all clouds together exceed
``max_points`` every cloud is thinned to every second point. The reference a map is scored
against (ground-truth depth along ground-truth poses) takes the same path: ``reference_points``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from continual_slam.geometry import backproject
from continual_slam.slam.base import check_settings, check_state

_PLY_VERTEX = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
)


def voxel_downsample(
    points: np.ndarray, colours: np.ndarray, voxel_size_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """One point per occupied voxel: the mean position and colour of the points in it.

    points: (P, 3) metres; colours: (P, 3) uint8; returns (Q, 3) float32 and (Q, 3) uint8, Q <= P,
    ordered by voxel index.
    """
    if len(points) == 0:
        return points.astype(np.float32).reshape(0, 3), colours.astype(np.uint8).reshape(0, 3)
    cells = np.floor(points / voxel_size_m).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)

    def mean(values: np.ndarray) -> np.ndarray:
        sums = np.stack(
            [np.bincount(inverse, values[:, c], minlength=len(counts)) for c in range(3)], -1
        )
        return sums / counts[:, None]

    return (
        mean(points.astype(np.float64)).astype(np.float32),
        np.round(mean(colours.astype(np.float64))).astype(np.uint8),
    )


@dataclass
class GroundTruthView:
    """One keyframe as the world really is, for the map's reference cloud.

    image: (3, H, W) in [0, 1] (the keyframe's, for colours); depth_m: (1, H, W) ground-truth
    z-depth in metres (inf: sky, NaN: no measurement); K: (3, 3) intrinsics at that size;
    T_world_cam: (4, 4) ground-truth pose in the map's world frame.
    """

    image: Tensor
    depth_m: Tensor
    K: Tensor
    T_world_cam: np.ndarray


class DenseMap:
    """Coloured points of every ``keyframe_every``-th used frame.

    Pixels with depth in [min_depth_m, max_depth_m] are kept (the far limit drops sky and the
    least reliable predicted depth); voxel_size_m: the grid of the per-keyframe and the final
    downsampling; max_points: bound on the points held (about 15 bytes each).
    """

    def __init__(
        self,
        keyframe_every: int = 5,
        voxel_size_m: float = 0.2,
        min_depth_m: float = 0.5,
        max_depth_m: float = 30.0,
        max_points: int = 2_000_000,
    ) -> None:
        if keyframe_every < 1 or max_points < 1:
            raise ValueError("keyframe_every and max_points must be at least 1")
        if not voxel_size_m > 0 or not 0 <= min_depth_m < max_depth_m:
            raise ValueError("need voxel_size_m > 0 and 0 <= min_depth_m < max_depth_m")
        self.keyframe_every = keyframe_every
        self.voxel_size_m = voxel_size_m
        self.min_depth_m = min_depth_m
        self.max_depth_m = max_depth_m
        self.max_points = max_points
        self.reset()

    def reset(self) -> None:
        self._clouds: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # key -> points_cam, colours

    @property
    def num_points(self) -> int:
        return sum(len(points) for points, _ in self._clouds.values())

    @property
    def keys(self) -> list[int]:
        return sorted(self._clouds)

    def cloud(self, key: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A keyframe's cloud in its camera frame: (P, 3) float32 metres, (P, 3) uint8 colours
        (arrays the map does not change later: thinning replaces them); None for a key that is
        not in the map."""
        return self._clouds.get(key)

    def is_keyframe(self, key: int) -> bool:
        return key % self.keyframe_every == 0

    @torch.no_grad()
    def camera_cloud(
        self, image: Tensor, depth: Tensor, K: Tensor
    ) -> tuple[np.ndarray, np.ndarray]:
        """One view's voxelised cloud in its camera frame, as a keyframe enters the map: pixels
        with finite depth in [min_depth_m, max_depth_m], back-projected and voxel-downsampled.

        image: (3, H, W) in [0, 1]; depth: (1, H, W) z-depth in metres; K: (3, 3); returns
        (P, 3) float32 metres and (P, 3) uint8 colours.
        """
        depth = depth.detach().float().cpu()
        points = backproject(depth[None], torch.linalg.inv(K.detach().float().cpu())[None])[0]
        colours = (image.detach().float().cpu().clamp(0, 1) * 255).round().to(torch.uint8)
        z = depth[0]
        keep = torch.isfinite(z) & (z >= self.min_depth_m) & (z <= self.max_depth_m)
        return voxel_downsample(
            points[keep].numpy(), colours.permute(1, 2, 0)[keep].numpy(), self.voxel_size_m
        )

    def add_keyframe(self, key: int, image: Tensor, depth: Tensor, K: Tensor) -> None:
        """image: (3, H, W) in [0, 1]; depth: (1, H, W) z-depth in metres; K: (3, 3)."""
        self._clouds[key] = self.camera_cloud(image, depth, K)
        while self.num_points > self.max_points:  # copies: views keep the unthinned arrays
            self._clouds = {k: (p[::2].copy(), c[::2].copy()) for k, (p, c) in self._clouds.items()}

    def _settings(self) -> dict:
        return {
            "keyframe_every": self.keyframe_every,
            "voxel_size_m": self.voxel_size_m,
            "min_depth_m": self.min_depth_m,
            "max_depth_m": self.max_depth_m,
            "max_points": self.max_points,
        }

    def state_dict(self) -> dict:
        """The settings and the keyframes' clouds in insertion order: (key, points_cam (P, 3)
        float32 metres, colours (P, 3) uint8)."""
        return {
            "type": type(self).__name__,
            "settings": self._settings(),
            "clouds": [
                (key, torch.from_numpy(points), torch.from_numpy(colours))
                for key, (points, colours) in self._clouds.items()
            ],
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(state, type(self).__name__, ("settings", "clouds"))
        check_settings(type(self).__name__, state["settings"], self._settings())
        self._clouds = {
            int(key): (np.array(points, np.float32), np.array(colours, np.uint8))
            for key, points, colours in state["clouds"]
        }

    def world_points(
        self, T_world_cam: np.ndarray, keys: Iterable[int] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """All keyframes' points (or those of ``keys``) in the world along T_world_cam
        (N, 4, 4), indexed by key, voxel-downsampled once more: (P, 3) float32 metres and
        (P, 3) uint8 colours."""
        clouds = self._clouds if keys is None else {key: self._clouds[key] for key in keys}
        return self._placed(clouds, T_world_cam)

    def reference_points(
        self, views: Mapping[int, GroundTruthView]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The cloud the map would be with exact depth and poses: each key's ground-truth view
        goes through the map's own path (camera_cloud, then world_points' placement and final
        downsampling), so map and reference differ only by what the estimates got wrong. Not
        thinned by max_points: the reference is the whole truth. Returns (Q, 3) float32 metres
        and (Q, 3) uint8 colours."""
        clouds = {key: self.camera_cloud(v.image, v.depth_m, v.K) for key, v in views.items()}
        return self._placed(clouds, {key: v.T_world_cam for key, v in views.items()})

    def _placed(
        self, clouds: Mapping[int, tuple[np.ndarray, np.ndarray]], T_world_cam
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame clouds placed along T_world_cam[key] (4, 4) and voxel-downsampled."""
        if not clouds:
            return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8)
        placed, colours = [], []
        for key, (points_cam, rgb) in sorted(clouds.items()):
            T = np.asarray(T_world_cam[key], np.float64)
            placed.append(points_cam @ T[:3, :3].T + T[:3, 3])
            colours.append(rgb)
        return voxel_downsample(np.concatenate(placed), np.concatenate(colours), self.voxel_size_m)


def ply_bytes(points: np.ndarray, colours: np.ndarray, binary: bool = True) -> bytes:
    """A PLY file of coloured vertices: points (P, 3) float, colours (P, 3) uint8."""
    if points.shape != colours.shape or points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points {points.shape} and colours {colours.shape} must both be (P, 3)")
    fmt = "binary_little_endian" if binary else "ascii"
    header = (
        f"ply\nformat {fmt} 1.0\ncomment continual_slam dense map, metres, world = first camera\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    vertices = np.empty(len(points), _PLY_VERTEX)
    for c, name in enumerate("xyz"):
        vertices[name] = points[:, c]
    for c, name in enumerate(("red", "green", "blue")):
        vertices[name] = colours[:, c]
    if binary:
        return header.encode() + vertices.tobytes()
    rows = "".join(
        f"{v['x']:.6g} {v['y']:.6g} {v['z']:.6g} {v['red']} {v['green']} {v['blue']}\n"
        for v in vertices
    )
    return (header + rows).encode()


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Points (P, 3) float32 and colours (P, 3) uint8 of a PLY written by :func:`ply_bytes`."""
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path} is not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    fmt = next(line.split()[1] for line in header if line.startswith("format"))
    count = next(int(line.split()[2]) for line in header if line.startswith("element vertex"))
    body = data[end + len(b"end_header\n") :]
    if fmt == "binary_little_endian":
        vertices = np.frombuffer(body, _PLY_VERTEX, count=count)
    elif fmt == "ascii":
        table = np.loadtxt(body.decode("ascii").splitlines(), ndmin=2).reshape(-1, 6)
        vertices = np.empty(len(table), _PLY_VERTEX)
        for c, name in enumerate(_PLY_VERTEX.names):
            vertices[name] = table[:, c]
    else:
        raise ValueError(f"{path}: unsupported PLY format {fmt!r}")
    points = np.stack([vertices[n] for n in ("x", "y", "z")], -1).astype(np.float32)
    colours = np.stack([vertices[n] for n in ("red", "green", "blue")], -1).astype(np.uint8)
    return points, colours


def plot_map_top_down(
    path: Path,
    points: np.ndarray,
    colours: np.ndarray,
    T_world_cam: np.ndarray,
    title: str,
    max_points: int = 200_000,
) -> None:
    """Bird's-eye PNG (x right, z forward, as the trajectory plot) of the coloured map with the
    trajectory on top; higher points are drawn over lower ones (y points down)."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 7))
    _draw_top_down(axes, points, colours / 255.0, T_world_cam, "trajectory", title, max_points)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_map_against_reference(
    path: Path,
    points: np.ndarray,
    distances_m: np.ndarray,
    T_world_cam: np.ndarray,
    reference_points: np.ndarray,
    reference_colours: np.ndarray,
    gt_T_world_cam: np.ndarray,
    title: str,
    max_distance_m: float = 1.0,
    max_points: int = 200_000,
) -> None:
    """Two bird's-eye panels on shared axes (x right, z forward): left the map, each point
    coloured by its distance to the reference (distances_m (P,), clipped at max_distance_m),
    with the estimated trajectory; right the reference (Q, 3) in its own colours (Q, 3) uint8
    with the ground-truth trajectory (N, 4, 4), both in the estimate's world frame. Where the
    map is wrong shows as colour on the left and as a shape that differs from the right."""
    plt = _pyplot()
    figure, (left, right) = plt.subplots(1, 2, figsize=(14, 6.5), sharex=True, sharey=True)
    scatter = _draw_top_down(
        left,
        points,
        np.asarray(distances_m, np.float64),
        T_world_cam,
        "estimated trajectory",
        "map along the estimated path",
        max_points,
        adjustable="box",
        cmap="viridis",
        vmin=0.0,
        vmax=max_distance_m,
    )
    # inset beside the panel, not taken from it: both panels keep the same size
    colour_bar = figure.colorbar(scatter, cax=left.inset_axes((1.03, 0.0, 0.03, 1.0)), extend="max")
    colour_bar.set_label("distance to reference [m]")
    _draw_top_down(
        right,
        reference_points,
        reference_colours / 255.0,
        gt_T_world_cam,
        "ground-truth trajectory",
        "reference: true depth along the true path",
        max_points,
        adjustable="box",
    )
    right.set_ylabel("")  # shared with the left panel, and it would crowd the colour bar
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_top_down(
    axes,
    points: np.ndarray,
    values: np.ndarray,
    T_world_cam: np.ndarray,
    label: str,
    title: str,
    max_points: int,
    adjustable: str = "datalim",
    **scatter,
):
    """Points (P, 3) seen from above with values (P,) or colours (P, 3) in [0, 1], at most
    max_points of them, higher ones over lower ones (y points down), and the trajectory's
    camera centres on top, at equal scale (axes sharing both limits need adjustable "box");
    returns the scatter (for a colour bar)."""
    stride = max(1, int(np.ceil(len(points) / max_points)))
    points, values = points[::stride], values[::stride]
    order = np.argsort(-points[:, 1], kind="stable")
    artist = axes.scatter(
        points[order, 0], points[order, 2], c=values[order], s=2.0, marker=".", lw=0, **scatter
    )
    axes.plot(T_world_cam[:, 0, 3], T_world_cam[:, 2, 3], "r-", lw=1, label=label)
    axes.set_xlabel("x [m]")
    axes.set_ylabel("z [m]")
    axes.set_title(title)
    axes.set_aspect("equal", adjustable=adjustable)
    axes.legend(loc="best")
    return artist
