"""Dense map: voxel downsampling, the memory bound, PLY files, points on the world's surfaces."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tests.slam.support import FIRST_LAP_FRAMES

from continual_slam.slam.dense_map import (
    DenseMap,
    plot_map_top_down,
    ply_bytes,
    read_ply,
    voxel_downsample,
)


def test_voxel_downsample_averages_each_voxel():
    points = np.array([[0.1, 0.1, 0.1], [0.3, 0.3, 0.3], [1.2, 0.1, 0.1], [-0.1, 0.0, 0.0]])
    colours = np.array([[0, 0, 0], [100, 50, 10], [255, 255, 255], [7, 7, 7]], np.uint8)
    out_points, out_colours = voxel_downsample(points, colours, 1.0)
    assert len(out_points) == 3  # (-1, -1, -1), (0, 0, 0) and (1, 0, 0)
    row = int(np.flatnonzero(np.isclose(out_points[:, 0], 0.2))[0])
    np.testing.assert_allclose(out_points[row], [0.2, 0.2, 0.2], atol=1e-6)
    np.testing.assert_array_equal(out_colours[row], [50, 25, 5])
    empty_points, empty_colours = voxel_downsample(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), 1)
    assert empty_points.shape == (0, 3) and empty_colours.dtype == np.uint8


def flat_wall(depth_m: float, height: int = 20, width: int = 30):
    K = torch.tensor([[20.0, 0, width / 2], [0, 20.0, height / 2], [0, 0, 1]])
    image = torch.rand(3, height, width, generator=torch.Generator().manual_seed(0))
    return image, torch.full((1, height, width), depth_m), K


def test_keyframe_points_follow_the_poses_given_at_export():
    image, depth, K = flat_wall(5.0)
    dense = DenseMap(keyframe_every=1, voxel_size_m=0.05)
    dense.add_keyframe(0, image, depth, K)
    at_origin, _ = dense.world_points(np.eye(4)[None])
    np.testing.assert_allclose(at_origin[:, 2], 5.0, atol=1e-5)
    moved = np.eye(4)
    moved[:3, 3] = (1.0, 0.0, 2.0)
    shifted, _ = dense.world_points(moved[None])
    np.testing.assert_allclose(shifted.mean(axis=0) - at_origin.mean(axis=0), [1, 0, 2], atol=1e-5)


def test_depth_outside_the_range_and_non_finite_depth_are_dropped():
    image, depth, K = flat_wall(5.0)
    depth[0, :5] = float("inf")
    depth[0, 5:10] = 0.2
    depth[0, 10:12] = float("nan")
    dense = DenseMap(keyframe_every=1, voxel_size_m=1e-3, min_depth_m=0.5, max_depth_m=30.0)
    dense.add_keyframe(0, image, depth, K)
    points, _ = dense.world_points(np.eye(4)[None])
    assert len(points) == 8 * 30 and np.allclose(points[:, 2], 5.0)


def test_memory_stays_under_max_points():
    image, depth, K = flat_wall(5.0)
    dense = DenseMap(keyframe_every=2, voxel_size_m=1e-3, max_points=1000)
    assert dense.is_keyframe(0) and not dense.is_keyframe(1)
    for key in range(0, 20, 2):
        dense.add_keyframe(key, image, depth, K)
        assert dense.num_points <= 1000
    assert dense.keys == list(range(0, 20, 2))
    assert dense.num_points > 250  # thinned by halves, not emptied
    dense.reset()
    assert dense.num_points == 0


def parse_header(data: bytes) -> list[str]:
    return data[: data.index(b"end_header\n")].decode("ascii").splitlines()


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip(tmp_path, binary):
    rng = np.random.default_rng(0)
    points = rng.normal(0, 10, (50, 3)).astype(np.float32)
    colours = rng.integers(0, 256, (50, 3)).astype(np.uint8)
    data = ply_bytes(points, colours, binary=binary)
    header = parse_header(data)
    assert header[0] == "ply"
    assert header[1] == f"format {'binary_little_endian' if binary else 'ascii'} 1.0"
    assert "element vertex 50" in header
    assert [h.split()[-1] for h in header if h.startswith("property")] == [
        "x", "y", "z", "red", "green", "blue"
    ]  # fmt: skip
    if binary:  # 3 float32 + 3 uint8 per vertex after the header
        assert len(data) - len(b"\n".join(h.encode() for h in header)) - 12 == 50 * 15
    path = tmp_path / "map.ply"
    path.write_bytes(data)
    read_points, read_colours = read_ply(path)
    np.testing.assert_allclose(read_points, points, rtol=1e-5)
    np.testing.assert_array_equal(read_colours, colours)


def test_ply_rejects_mismatched_arrays_and_foreign_files(tmp_path):
    with pytest.raises(ValueError):
        ply_bytes(np.zeros((3, 3)), np.zeros((2, 3), np.uint8))
    (tmp_path / "x.ply").write_bytes(b"not a ply")
    with pytest.raises(ValueError, match="not a PLY"):
        read_ply(tmp_path / "x.ply")


def on_world_surfaces(loop_scene, points_world: np.ndarray) -> float:
    """Fraction of points on the ground (city y = 0) or within 0.25 m of a box of the city."""
    T_city_world = loop_scene.scene.trajectory.T_city_cam[0]
    city = points_world @ T_city_world[:3, :3].T + T_city_world[:3, 3]
    ground = np.abs(city[:, 1]) < 0.05
    rest = city[~ground][:: max(1, int((~ground).sum()) // 3000)].astype(np.float32)
    near_box = loop_scene.scene.layout.boxes.contains(rest, margin_m=0.25)
    return (ground.sum() + near_box.mean() * (~ground).sum()) / len(city)


def test_written_map_of_ground_truth_depth_lies_on_the_world_surfaces(loop_scene, tmp_path):
    """Ground-truth depth along ground-truth poses: the PLY's points lie on the city's ground and
    boxes; the same map 1.5 m off does not (so the check can fail)."""
    dense = DenseMap(keyframe_every=4, voxel_size_m=0.2)
    for k in range(0, FIRST_LAP_FRAMES, 4):
        frame = loop_scene.frames[k]
        dense.add_keyframe(k, frame.image, loop_scene.depth_m[k], frame.K)
    points, colours = dense.world_points(loop_scene.T_world_cam)
    (tmp_path / "map.ply").write_bytes(ply_bytes(points, colours))
    read_points, read_colours = read_ply(tmp_path / "map.ply")
    assert len(read_points) > 10_000 and read_colours.shape == (len(read_points), 3)
    assert on_world_surfaces(loop_scene, read_points) > 0.99
    shifted = loop_scene.T_world_cam.copy()
    shifted[:, 0, 3] += 1.5
    assert on_world_surfaces(loop_scene, dense.world_points(shifted)[0]) < 0.9

    plot_map_top_down(
        tmp_path / "map.png", read_points, read_colours, loop_scene.T_world_cam, "map"
    )
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
