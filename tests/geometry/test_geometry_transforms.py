import math

import pytest
import torch

from continual_slam.geometry import (
    axis_angle_to_matrix,
    invert_transform,
    matrix_to_axis_angle,
    pose_vector_to_transform,
    transform_to_pose_vector,
)


def random_axis_angles(angles: torch.Tensor, seed: int = 0) -> torch.Tensor:
    """(N, 3) vectors with the given angles about random unit axes."""
    generator = torch.Generator().manual_seed(seed)
    axes = torch.randn(angles.shape[0], 3, generator=generator, dtype=torch.float64)
    return axes / axes.norm(dim=-1, keepdim=True) * angles[:, None]


ANGLES = torch.tensor(
    [0.0, 1e-9, 1e-6, 9.9e-4, 1.1e-3, 0.01, 0.3, 1.0, 2.0, 3.0, math.pi - 1e-3, math.pi - 1e-6],
    dtype=torch.float64,
)


def test_rotation_is_orthonormal_with_unit_determinant():
    rotation = axis_angle_to_matrix(random_axis_angles(torch.rand(64, dtype=torch.float64) * 6.0))
    identity = torch.eye(3, dtype=torch.float64).expand(64, 3, 3)
    torch.testing.assert_close(rotation @ rotation.transpose(-1, -2), identity)
    torch.testing.assert_close(torch.linalg.det(rotation), torch.ones(64, dtype=torch.float64))


def test_axis_angle_to_matrix_matches_matrix_exponential():
    axis_angle = random_axis_angles(ANGLES)
    x, y, z = axis_angle.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(-1, 3, 3)
    torch.testing.assert_close(axis_angle_to_matrix(axis_angle), torch.linalg.matrix_exp(skew))


def test_axis_angle_round_trip_including_near_zero_and_near_pi():
    axis_angle = random_axis_angles(ANGLES)
    recovered = matrix_to_axis_angle(axis_angle_to_matrix(axis_angle))
    torch.testing.assert_close(recovered, axis_angle, atol=1e-7, rtol=1e-6)


def test_rotation_by_pi_round_trips_as_a_matrix():
    # At exactly pi the vector is defined up to sign; the rotation itself must be recovered.
    rotation = axis_angle_to_matrix(random_axis_angles(torch.full((8,), math.pi)))
    recovered = axis_angle_to_matrix(matrix_to_axis_angle(rotation))
    torch.testing.assert_close(recovered, rotation, atol=1e-7, rtol=0)


def test_round_trip_in_float32():
    axis_angle = random_axis_angles(torch.rand(32, dtype=torch.float64) * 3.0).float()
    recovered = matrix_to_axis_angle(axis_angle_to_matrix(axis_angle))
    torch.testing.assert_close(recovered, axis_angle, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("scale", [1e-5, 1.0], ids=["taylor_branch", "rodrigues_branch"])
def test_axis_angle_to_matrix_gradcheck(scale):
    generator = torch.Generator().manual_seed(1)
    axis_angle = scale * torch.randn(4, 3, generator=generator, dtype=torch.float64)
    axis_angle.requires_grad_(True)
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (axis_angle,))


def test_gradient_is_finite_at_identity():
    axis_angle = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    axis_angle_to_matrix(axis_angle).sum().backward()
    assert torch.isfinite(axis_angle.grad).all()


def test_pose_vector_round_trip():
    axis_angle = random_axis_angles(ANGLES[:-2])
    translation = torch.randn(axis_angle.shape[0], 3, dtype=torch.float64)
    transform = pose_vector_to_transform(axis_angle, translation)
    assert transform.shape == (axis_angle.shape[0], 4, 4)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
    torch.testing.assert_close(transform[:, 3], bottom.expand(axis_angle.shape[0], 4))
    recovered_axis_angle, recovered_translation = transform_to_pose_vector(transform)
    torch.testing.assert_close(recovered_axis_angle, axis_angle, atol=1e-7, rtol=1e-6)
    torch.testing.assert_close(recovered_translation, translation)


def test_transform_maps_source_points_to_destination():
    # T_dst_src applied to a point is R p + t.
    axis_angle = torch.tensor([[0.0, 0.0, math.pi / 2]], dtype=torch.float64)
    translation = torch.tensor([[1.0, 2.0, 3.0]], dtype=torch.float64)
    transform = pose_vector_to_transform(axis_angle, translation)
    point = torch.tensor([1.0, 0.0, 0.0, 1.0], dtype=torch.float64)
    expected = torch.tensor([1.0, 3.0, 3.0, 1.0], dtype=torch.float64)
    torch.testing.assert_close(transform[0] @ point, expected)


def test_invert_transform_is_the_inverse():
    axis_angle = random_axis_angles(torch.rand(6, dtype=torch.float64) * 3.0)
    translation = torch.randn(6, 3, dtype=torch.float64)
    transform = pose_vector_to_transform(axis_angle, translation).reshape(2, 3, 4, 4)
    inverse = invert_transform(transform)
    identity = torch.eye(4, dtype=torch.float64).expand(2, 3, 4, 4)
    torch.testing.assert_close(inverse @ transform, identity)
    torch.testing.assert_close(transform @ inverse, identity)
    torch.testing.assert_close(inverse, torch.linalg.inv(transform))
    torch.testing.assert_close(invert_transform(transform[0, 0]), inverse[0, 0])


def test_shape_errors():
    with pytest.raises(ValueError):
        axis_angle_to_matrix(torch.zeros(2, 4))
    with pytest.raises(ValueError):
        matrix_to_axis_angle(torch.zeros(2, 4, 4))
    with pytest.raises(ValueError):
        pose_vector_to_transform(torch.zeros(2, 3), torch.zeros(3, 3))
    with pytest.raises(ValueError):
        invert_transform(torch.zeros(3, 3))
