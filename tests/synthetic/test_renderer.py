import numpy as np
import pytest
import torch
from kornia.geometry.linalg import transform_points

from continual_slam.geometry import backproject, warp_image
from continual_slam.synthetic.environments import get_environment, list_environments
from continual_slam.synthetic.layout import Boxes, CityLayout, generate_grid
from continual_slam.synthetic.raycast import _slab, camera_rays, cast
from continual_slam.synthetic.renderer import Renderer
from continual_slam.synthetic.scene import SyntheticScene, intrinsics

ENVIRONMENTS = [name for name, _ in list_environments()]


def _single_box_layout(lo, hi) -> CityLayout:
    env = get_environment("kitti_like")
    boxes = Boxes(
        lo=np.array([lo], np.float32),
        hi=np.array([hi], np.float32),
        material=np.zeros(1, np.int16),
        colour=np.full((1, 3), 0.5, np.float32),
        bay_m=np.full(1, 3.0, np.float32),
        floor_m=np.full(1, 3.0, np.float32),
        variant=np.zeros(1, np.float32),
    )
    return CityLayout(grid=generate_grid(env, 0), boxes=boxes)


def _camera(height_m=1.5) -> np.ndarray:
    T = np.eye(4)
    T[1, 3] = -height_m  # level camera looking north (+z), 1.5 m above the ground
    return T


def test_depth_is_z_depth_of_a_wall_and_the_ground_with_sky_at_infinity():
    K = intrinsics(get_environment("kitti_like"), 32, 96)
    layout = _single_box_layout((-4.0, -6.0, 20.0), (4.0, 0.0, 22.0))  # a wall 20 m ahead
    hits, rays = cast(layout.boxes, _camera(), K, 32, 96, max_distance_m=500.0)
    depth = hits.depth.reshape(32, 96)
    wall = hits.box.reshape(32, 96) == 0
    assert wall.sum() > 100
    np.testing.assert_allclose(depth[wall], 20.0, rtol=1e-5)  # fronto-parallel: constant z
    assert (hits.axis[hits.box == 0] == 2).all()
    ground = (hits.box < 0) & np.isfinite(hits.depth)
    ray_y = rays[ground, 1]
    np.testing.assert_allclose(hits.depth[ground], 1.5 / ray_y, rtol=1e-5)
    assert np.isinf(depth[0]).any() and not np.isinf(depth[-1]).any()


def test_culling_and_tiling_find_the_same_nearest_hit_as_brute_force():
    for name in ("kitti_like", "robotcar_like"):
        scene = SyntheticScene(name, 1, 200, 24, 72)
        for index in (0, 120, 199):
            T = scene.trajectory.T_city_cam[index]
            hits, rays = cast(scene.layout.boxes, T, scene.K, 24, 72, max_distance_m=1e4)
            origin = T[:3, 3].astype(np.float32)
            inv = (1.0 / np.where(np.abs(rays) < 1e-12, 1e-12, rays)).astype(np.float32)
            expected = np.where(rays[:, 1] > 1e-9, -origin[1] / rays[:, 1], np.inf)
            for start in range(0, len(scene.layout.boxes), 2048):
                lo = scene.layout.boxes.lo[start : start + 2048]
                hi = scene.layout.boxes.hi[start : start + 2048]
                expected = np.minimum(expected, _slab(origin, inv, lo, hi).min(axis=1))
            np.testing.assert_allclose(hits.depth, expected, rtol=1e-6)


def _as_depth(depth: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.where(np.isfinite(depth), depth, 1e4)).float()[None, None]


def _as_image(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(rgb).permute(2, 0, 1)[None]


def _warp_errors(scene, target_index, source_index, offset_m):
    """Mean L1 of the source warped into the target with the true depth, with the true pose and
    with the pose shifted sideways by offset_m, over pixels that both frames see."""
    source, target = scene.render(source_index), scene.render(target_index)
    T_true = np.linalg.inv(scene.T_world_cam[source_index]) @ scene.T_world_cam[target_index]
    T_wrong = T_true.copy()
    T_wrong[0, 3] += offset_m
    depth_target = _as_depth(target.depth_m)
    K = torch.from_numpy(scene.K).float()[None]
    T = torch.from_numpy(T_true).float()[None]
    # Visible in both: in front of and inside the source, not sky, and not occluded there (the
    # source sees this very point at the pixel it projects to).
    seen_depth, valid = warp_image(_as_depth(source.depth_m), depth_target, T, K)
    height, width = depth_target.shape[-2:]
    points = backproject(depth_target, torch.linalg.inv(K)).reshape(1, -1, 3)
    z_source = transform_points(T, points)[..., 2].reshape(1, 1, height, width)
    visible = (
        valid
        & torch.from_numpy(np.isfinite(target.depth_m))[None, None]
        & ((z_source - seen_depth).abs() < 0.03 * z_source)
    )
    assert visible.float().mean() > 0.5
    errors = []
    for transform in (T_true, T_wrong):
        warped, _ = warp_image(
            _as_image(source.rgb), depth_target, torch.from_numpy(transform).float()[None], K
        )
        error = (warped - _as_image(target.rgb)).abs().mean(dim=1, keepdim=True)
        errors.append(error[visible].mean().item())
    return errors


@pytest.mark.parametrize("name", ENVIRONMENTS)
def test_warping_with_true_depth_and_pose_is_photometrically_consistent(name):
    env = get_environment(name)
    scene = SyntheticScene(name, 1, 200, env.image_height // 2, env.image_width // 2)
    moving = np.flatnonzero(scene.speeds_mps[1:] > 2.0) + 1
    assert moving.size > 20, "the test needs frames in motion"
    for t in moving[[moving.size // 3, -1]]:
        true_error, wrong_error = _warp_errors(scene, t, t - 1, offset_m=0.5)
        assert true_error < 0.03
        assert wrong_error > 1.6 * true_error and wrong_error > true_error + 0.005


def test_image_statistics_differ_between_environments():
    statistics = {}
    for name in ENVIRONMENTS:
        scene = SyntheticScene(name, 1, 120, 32, 96)
        images = np.stack([scene.render(t).rgb for t in (40, 80, 119)])
        luma = images @ np.array([0.299, 0.587, 0.114], np.float32)
        statistics[name] = np.concatenate(
            [images.mean(axis=(0, 1, 2)), [luma.std(), images.std(axis=-1).mean()]]
        )
    for i, a in enumerate(ENVIRONMENTS):
        for b in ENVIRONMENTS[i + 1 :]:
            gap = np.linalg.norm(statistics[a] - statistics[b])
            assert gap > 0.05, f"{a} and {b} look alike (statistics differ by {gap:.3f})"


def test_frames_are_valid_images_and_noise_is_fresh_per_frame_but_reproducible():
    scene = SyntheticScene("robotcar_like", 1, 40, 24, 32)
    frame = scene.render(5)
    assert frame.rgb.shape == (24, 32, 3) and frame.rgb.dtype == np.float32
    assert frame.depth_m.shape == (24, 32) and frame.depth_m.dtype == np.float32
    assert 0.0 <= frame.rgb.min() and frame.rgb.max() <= 1.0
    assert (frame.depth_m > 0).all()
    np.testing.assert_array_equal(scene.render(5).rgb, frame.rgb)
    standing = np.flatnonzero(np.diff(scene.trajectory.distance_m) == 0)
    assert standing.size, "scene 1 of robotcar_like starts from rest"
    a, b = scene.render(int(standing[0])), scene.render(int(standing[0]) + 1)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)  # same pose, same geometry
    assert not np.array_equal(a.rgb, b.rgb)  # sensor noise differs
    assert np.abs(a.rgb - b.rgb).mean() < 3 * scene.env.noise_std


def test_rays_have_unit_camera_depth():
    K = intrinsics(get_environment("cityscapes_like"), 16, 32)
    R = np.eye(3)
    rays = camera_rays(K, R, 16, 32)
    np.testing.assert_allclose(rays[:, 2], 1.0)
    renderer = Renderer(
        _single_box_layout((0, -3, 10), (1, 0, 11)), get_environment("kitti_like"), K, 16, 32
    )
    assert renderer.render(_camera()).rgb.shape == (16, 32, 3)
