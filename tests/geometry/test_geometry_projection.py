import numpy as np
import pytest
import torch
import torch.nn.functional as F

from continual_slam.geometry import (
    axis_angle_to_matrix,
    backproject,
    disparity_to_depth,
    invert_transform,
    pixels_to_grid,
    project,
    reproject,
    reproject_to_grid,
    rescale_intrinsics,
    sample_grid,
    sample_image,
    warp_image,
)


def random_intrinsics(batch: int, height: int, width: int, generator, dtype=torch.float64):
    """(B, 3, 3) intrinsics with random focal lengths and principal points."""
    K = torch.zeros(batch, 3, 3, dtype=dtype)
    K[:, 0, 0] = 30.0 + 70.0 * torch.rand(batch, generator=generator, dtype=dtype)
    K[:, 1, 1] = 30.0 + 70.0 * torch.rand(batch, generator=generator, dtype=dtype)
    K[:, 0, 2] = width * (0.3 + 0.4 * torch.rand(batch, generator=generator, dtype=dtype))
    K[:, 1, 2] = height * (0.3 + 0.4 * torch.rand(batch, generator=generator, dtype=dtype))
    K[:, 2, 2] = 1.0
    return K


def pixel_grid(batch: int, height: int, width: int, dtype=torch.float64) -> torch.Tensor:
    v, u = torch.meshgrid(
        torch.arange(height, dtype=dtype), torch.arange(width, dtype=dtype), indexing="ij"
    )
    return torch.stack([u, v], dim=-1).expand(batch, height, width, 2)


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
def test_backproject_then_project_round_trips_pixels(size):
    height, width = size
    generator = torch.Generator().manual_seed(0)
    K = random_intrinsics(3, height, width, generator)
    depth = 0.5 + 50.0 * torch.rand(3, 1, height, width, generator=generator, dtype=torch.float64)
    points = backproject(depth, torch.linalg.inv(K))
    assert points.shape == (3, height, width, 3)
    torch.testing.assert_close(points[..., 2], depth[:, 0])
    pixels = project(points, K)
    torch.testing.assert_close(pixels, pixel_grid(3, height, width), atol=1e-9, rtol=0)


def test_backproject_matches_pinhole_formula():
    K = torch.tensor([[[50.0, 0.0, 10.0], [0.0, 40.0, 5.0], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    depth = torch.full((1, 1, 8, 12), 2.0, dtype=torch.float64)
    points = backproject(depth, torch.linalg.inv(K))
    # pixel (u=3, v=7): ((u - cx) z / fx, (v - cy) z / fy, z)
    expected = torch.tensor([(3 - 10) * 2.0 / 50.0, (7 - 5) * 2.0 / 40.0, 2.0], dtype=torch.float64)
    torch.testing.assert_close(points[0, 7, 3], expected)


def test_pixels_to_grid_samples_pixel_centres_exactly():
    height, width = 5, 7
    image = torch.rand(2, 3, height, width, dtype=torch.float64)
    grid = pixels_to_grid(pixel_grid(2, height, width), height, width)
    torch.testing.assert_close(
        grid[0, 0, 0], torch.tensor([-1 + 1 / width, -1 + 1 / height]).double()
    )
    sampled = F.grid_sample(
        image, grid, mode="bilinear", padding_mode="border", align_corners=False
    )
    torch.testing.assert_close(sampled, image, atol=1e-12, rtol=0)


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
def test_identity_pose_warps_image_onto_itself(size, intrinsics):
    height, width = size
    generator = torch.Generator().manual_seed(2)
    image = torch.rand(3, 3, height, width, generator=generator, dtype=torch.float64)
    depth = 0.1 + 80.0 * torch.rand(3, 1, height, width, generator=generator, dtype=torch.float64)
    identity = torch.eye(4, dtype=torch.float64).expand(3, 4, 4)
    warped, valid = warp_image(image, depth, identity, intrinsics(height, width, 3))
    assert warped.shape == image.shape and valid.shape == (3, 1, height, width)
    assert valid.dtype == torch.bool and valid.all()
    assert (warped - image).abs().max() < 1e-10


def test_identity_pose_in_float32(intrinsics):
    # float32 rounding moves the projected pixel by up to about one ulp of u (1e-5 px at
    # u = 100), which a random (high-contrast) image turns into a colour error of that order.
    generator = torch.Generator().manual_seed(3)
    image = torch.rand(2, 3, 37, 101, generator=generator)
    depth = 0.1 + 80.0 * torch.rand(2, 1, 37, 101, generator=generator)
    identity = torch.eye(4).expand(2, 4, 4)
    warped, valid = warp_image(image, depth, identity, intrinsics(37, 101, 2, torch.float32))
    assert valid.all()
    assert (warped - image).abs().max() < 5e-5


def test_warp_is_batch_size_agnostic(plane_scene, rigid_transform):
    scene = plane_scene(37, 101, batch=3)
    target, depth = scene.render()
    transforms = torch.cat(
        [
            rigid_transform(1.0, 0.0, (0.0, 0.0, 0.5)),
            rigid_transform(-2.0, 1.0, (0.2, 0.0, 0.3)),
            rigid_transform(0.0, 0.0, (0.0, 0.1, -0.4)),
        ]
    )
    source, _ = scene.render(transforms)
    depth = depth * torch.linspace(0.8, 1.2, 3, dtype=depth.dtype)[:, None, None, None]
    warped, valid = warp_image(source, depth, transforms, scene.K)
    for i in range(3):
        one = slice(i, i + 1)
        warped_one, valid_one = warp_image(source[one], depth[one], transforms[one], scene.K[one])
        torch.testing.assert_close(warped_one, warped[one], atol=1e-12, rtol=0)
        assert torch.equal(valid_one, valid[one])


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
def test_known_motion_reconstructs_target(size, plane_scene, rigid_transform):
    height, width = size
    scene = plane_scene(height, width, batch=2)
    target, depth = scene.render()
    T_source_target = rigid_transform(1.5, 0.5, (0.05, 0.02, 0.5), batch=2)
    source, _ = scene.render(T_source_target)

    def l1(transform):
        warped, valid = warp_image(source, depth, transform, scene.K)
        return (warped - target).abs().mean(dim=1, keepdim=True)[valid].mean(), valid

    true_error, valid = l1(T_source_target)
    assert valid.all()  # the camera moves forward, so the source sees the whole target view
    assert true_error < 0.01
    wrong_poses = {
        "translation_x_0.3m": rigid_transform(1.5, 0.5, (0.35, 0.02, 0.5), batch=2),
        "yaw_2deg": rigid_transform(3.5, 0.5, (0.05, 0.02, 0.5), batch=2),
        "inverted": invert_transform(T_source_target),
    }
    for name, transform in wrong_poses.items():
        assert l1(transform)[0] > 8 * true_error, name


def test_warp_gradients_reach_depth_and_pose(plane_scene, rigid_transform):
    scene = plane_scene(32, 96)
    target, depth = scene.render()
    T_source_target = rigid_transform(1.0, 0.0, (0.0, 0.0, 0.5))
    source, _ = scene.render(T_source_target)
    depth = depth.clone().requires_grad_(True)
    T_source_target.requires_grad_(True)
    warped, _ = warp_image(source, depth * 1.1, T_source_target, scene.K)
    (warped - target).abs().mean().backward()
    assert depth.grad.abs().sum() > 0
    assert T_source_target.grad[:, :3, :].abs().sum() > 0


def test_points_behind_or_outside_are_invalid(intrinsics):
    image = torch.rand(1, 3, 16, 24, dtype=torch.float64)
    depth = torch.full((1, 1, 16, 24), 5.0, dtype=torch.float64)
    K = intrinsics(16, 24)
    behind = torch.eye(4, dtype=torch.float64)[None].clone()
    behind[0, 2, 3] = -10.0
    _, valid = warp_image(image, depth, behind, K)
    assert not valid.any()
    sideways = torch.eye(4, dtype=torch.float64)[None].clone()
    sideways[0, 0, 3] = 100.0
    warped, valid = warp_image(image, depth, sideways, K)
    assert not valid.any()
    # Border padding: samples beyond the right edge repeat the last column of their row.
    torch.testing.assert_close(warped, image[..., -1:].expand_as(image))


def test_warp_rejects_mismatched_depth():
    with pytest.raises(ValueError):
        warp_image(
            torch.rand(1, 3, 8, 8), torch.rand(1, 1, 4, 4), torch.eye(4)[None], torch.eye(3)[None]
        )


def test_rescale_intrinsics_keeps_pixel_centres():
    K = torch.tensor([[100.0, 0.0, 50.0], [0.0, 80.0, 20.0], [0.0, 0.0, 1.0]])
    expected = torch.tensor([[50.0, 0.0, 24.75], [0.0, 20.0, 4.625], [0.0, 0.0, 1.0]])
    torch.testing.assert_close(rescale_intrinsics(K, 0.5, 0.25), expected)
    batched = rescale_intrinsics(K.expand(3, 3, 3), 0.5, 0.25)
    assert batched.shape == (3, 3, 3)
    torch.testing.assert_close(batched, expected.expand(3, 3, 3))
    # a projected point moves exactly as its pixel does under the resize: u' = (u + 0.5) s - 0.5
    point = torch.tensor([0.3, -0.2, 2.0])
    u, v = (K @ point)[:2] / point[2]
    u_small, v_small = (expected @ point)[:2] / point[2]
    torch.testing.assert_close(u_small, (u + 0.5) * 0.5 - 0.5)
    torch.testing.assert_close(v_small, (v + 0.5) * 0.25 - 0.5)


def test_rescaled_intrinsics_render_the_downsampled_image():
    from continual_slam.data.resize import resize_images
    from continual_slam.data.toy import render_street

    K = np.array([[110.0, 0.0, 95.5], [0.0, 110.0, 31.5], [0.0, 0.0, 1.0]])
    T_world_cam = np.eye(4)
    big, _ = render_street(T_world_cam, K, 64, 192)
    K_small = rescale_intrinsics(torch.from_numpy(K), 0.5, 0.5).numpy()
    small, _ = render_street(T_world_cam, K_small, 32, 96)
    downsampled = resize_images(torch.from_numpy(big).permute(2, 0, 1)[None], 32, 96)[0]
    exact = (downsampled - torch.from_numpy(small).permute(2, 0, 1)).abs().mean()
    K_naive = K_small.copy()
    K_naive[:2, 2] = K[:2, 2] * 0.5  # Monodepth2's rescale, a quarter pixel off
    naive, _ = render_street(T_world_cam, K_naive, 32, 96)
    off = (downsampled - torch.from_numpy(naive).permute(2, 0, 1)).abs().mean()
    assert exact < off


def test_disparity_to_depth():
    disparity = torch.tensor([0.01, 0.5, 1.0])
    torch.testing.assert_close(disparity_to_depth(disparity, min_depth=0.1), 0.1 / disparity)
    bounded = disparity_to_depth(torch.tensor([0.0, 1.0]), min_depth=0.1, max_depth=100.0)
    torch.testing.assert_close(bounded, torch.tensor([100.0, 0.1]))


def test_saturated_disparity_gives_finite_depth():
    depth = disparity_to_depth(torch.zeros(1, 1, 2, 2), min_depth=0.1)
    assert torch.isfinite(depth).all() and depth.max() == pytest.approx(1e6, rel=1e-3)


def test_non_finite_depth_is_invalid_and_its_backward_does_not_crash():
    # grid_sample's CPU backward segfaults on NaN coordinates; warp_image must never pass them.
    depth = torch.full((2, 1, 16, 24), 3.0)
    depth[0, 0, 4:8, 4:8] = float("inf")
    depth[1, 0, 0, 0] = float("nan")
    image = torch.rand(2, 3, 16, 24, requires_grad=True)
    T = torch.eye(4).repeat(2, 1, 1)
    T[:, 0, 3] = 0.2
    K = torch.tensor([[20.0, 0, 12], [0, 20.0, 8], [0, 0, 1]]).repeat(2, 1, 1)
    warped, valid = warp_image(image, depth, T, K)
    assert not valid[0, 0, 4:8, 4:8].any() and not valid[1, 0, 0, 0]
    warped.sum().backward()
    assert torch.isfinite(image.grad).all()


def test_reproject_equals_backproject_transform_project():
    # The folded form d (K R K^-1) p + K t against the three steps it replaces.
    height, width = 13, 21
    generator = torch.Generator().manual_seed(3)
    K = random_intrinsics(2, height, width, generator)
    depth = 0.5 + 20.0 * torch.rand(2, 1, height, width, generator=generator, dtype=torch.float64)
    rotation = axis_angle_to_matrix(
        0.2 * torch.randn(2, 3, generator=generator, dtype=torch.float64)
    )
    T_source_target = torch.eye(4, dtype=torch.float64).repeat(2, 1, 1)
    T_source_target[:, :3, :3] = rotation
    T_source_target[:, :3, 3] = 0.5 * torch.randn(2, 3, generator=generator, dtype=torch.float64)
    points_target = backproject(depth, torch.linalg.inv(K))
    points_source = (
        points_target @ rotation[:, None].transpose(-1, -2) + T_source_target[:, None, None, :3, 3]
    )
    pixels, depth_source = reproject(depth, T_source_target, K)
    torch.testing.assert_close(depth_source, points_source[..., 2], atol=1e-10, rtol=0)
    # Points behind the source camera give meaningless pixels in both forms (flagged invalid).
    in_front = points_source[..., 2] > 0
    assert in_front.float().mean() > 0.5
    torch.testing.assert_close(
        pixels[in_front], project(points_source, K)[in_front], atol=1e-9, rtol=0
    )


def test_sample_image_at_pixel_centres_returns_the_pixels():
    image = torch.rand(2, 3, 6, 9, dtype=torch.float64)
    torch.testing.assert_close(sample_image(image, pixel_grid(2, 6, 9)), image)


def random_motion(batch: int, generator, dtype=torch.float64) -> torch.Tensor:
    """(B, 4, 4) rigid transforms with rotations of about 0.2 rad and translations of 0.5 m."""
    T = torch.eye(4, dtype=dtype).repeat(batch, 1, 1)
    T[:, :3, :3] = axis_angle_to_matrix(
        0.2 * torch.randn(batch, 3, generator=generator, dtype=dtype)
    )
    T[:, :3, 3] = 0.5 * torch.randn(batch, 3, generator=generator, dtype=dtype)
    return T


def traced_grid(depth, T_source_target, K):
    """What reproject_to_grid replaces, step by step (autograd records every step)."""
    height, width = depth.shape[-2:]
    grid = pixels_to_grid(reproject(depth, T_source_target, K)[0], height, width)
    return torch.nan_to_num(grid, nan=2.0).clamp(-2.0, 2.0)


def test_reproject_to_grid_equals_the_normalised_pixels_and_their_gradient():
    # Some points land behind the source camera (the depth clamp) and many outside the image
    # (the [-2, 2] clamp), so every branch of the closed-form gradient is exercised.
    height, width = 11, 17
    generator = torch.Generator().manual_seed(4)
    K = random_intrinsics(3, height, width, generator)
    depth = 0.5 + 20.0 * torch.rand(3, 1, height, width, generator=generator, dtype=torch.float64)
    T_source_target = random_motion(3, generator)
    T_source_target[0, 2, 3] = -8.0  # a large backward step: many points behind the camera
    weights = torch.randn(3, height, width, 2, generator=generator, dtype=torch.float64)
    grads = []
    for grid_fn in (reproject_to_grid, traced_grid):
        inputs = (depth.clone().requires_grad_(), T_source_target.clone().requires_grad_())
        grid = grid_fn(inputs[0], inputs[1], K)
        grads.append((grid, *torch.autograd.grad((grid * weights).sum(), inputs)))
    closed, traced = grads
    clamped = traced[0].abs() == 2.0
    assert 0.05 < clamped.float().mean() < 0.95
    for got, expected in zip(closed, traced, strict=True):
        torch.testing.assert_close(got, expected, atol=1e-10, rtol=1e-10)


def test_reproject_to_grid_passes_gradcheck():
    generator = torch.Generator().manual_seed(5)
    K = random_intrinsics(2, 4, 5, generator)
    depth = 1.0 + 5.0 * torch.rand(2, 1, 4, 5, generator=generator, dtype=torch.float64)
    T_source_target = random_motion(2, generator)
    assert torch.autograd.gradcheck(
        lambda d, T: reproject_to_grid(d, T, K),
        (depth.requires_grad_(), T_source_target.requires_grad_()),
    )


def test_reproject_to_grid_at_the_identity_samples_the_image_itself():
    generator = torch.Generator().manual_seed(6)
    K = random_intrinsics(2, 6, 9, generator)
    image = torch.rand(2, 3, 6, 9, generator=generator, dtype=torch.float64)
    depth = 1.0 + torch.rand(2, 1, 6, 9, generator=generator, dtype=torch.float64)
    grid = reproject_to_grid(depth, torch.eye(4, dtype=torch.float64).repeat(2, 1, 1), K)
    torch.testing.assert_close(sample_grid(image, grid), image, atol=1e-12, rtol=0)
