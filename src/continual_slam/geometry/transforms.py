"""SE(3) parameterisation: axis-angle + translation <-> 4x4 homogeneous transforms.

Transforms are named ``T_dst_src``: they map points from the ``src`` frame to the ``dst`` frame,
``p_dst = R p_src + t`` with ``T = [R | t]``.
"""

from __future__ import annotations

import torch
from kornia.geometry.conversions import (
    axis_angle_to_rotation_matrix,
    rotation_matrix_to_axis_angle,
)


def _check_last_dims(
    name: str, tensor: torch.Tensor, dims: tuple[int, ...], batched: bool = True
) -> None:
    if tensor.ndim < len(dims) + batched or tuple(tensor.shape[-len(dims) :]) != dims:
        expected = ", ".join(["B" if batched else "...", *map(str, dims)])
        raise ValueError(f"{name} must have shape ({expected}), got {tuple(tensor.shape)}")


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices from axis-angle vectors by Rodrigues' formula.

    Near zero angle a Taylor expansion is used, so the map is exact and differentiable at the
    identity (kornia's implementation).

    Args:
        axis_angle: (B, 3) rotation axis scaled by the angle in radians.

    Returns:
        (B, 3, 3) rotation matrices.
    """
    _check_last_dims("axis_angle", axis_angle, (3,))
    return axis_angle_to_rotation_matrix(axis_angle)


def matrix_to_axis_angle(rotation: torch.Tensor) -> torch.Tensor:
    """Axis-angle vectors (angle in [0, pi]) from rotation matrices.

    Goes through a quaternion (kornia), which stays accurate near 0 and near pi where the
    trace-based formula loses precision.

    Args:
        rotation: (B, 3, 3) rotation matrices.

    Returns:
        (B, 3) axis-angle vectors in radians.
    """
    _check_last_dims("rotation", rotation, (3, 3))
    return rotation_matrix_to_axis_angle(rotation)


def pose_vector_to_transform(axis_angle: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """Homogeneous transforms ``[R | t]`` from axis-angle rotations and translations.

    Args:
        axis_angle: (B, 3) rotation in radians.
        translation: (B, 3) translation in metres.

    Returns:
        (B, 4, 4) transforms.
    """
    _check_last_dims("translation", translation, (3,))
    if axis_angle.shape != translation.shape:
        raise ValueError(
            f"axis_angle {tuple(axis_angle.shape)} and translation {tuple(translation.shape)} "
            "must have the same shape"
        )
    rotation = axis_angle_to_matrix(axis_angle)
    top = torch.cat([rotation, translation.unsqueeze(-1)], dim=-1)
    bottom = torch.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def transform_to_pose_vector(transform: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Axis-angle rotation and translation of homogeneous transforms.

    Args:
        transform: (B, 4, 4) rigid transforms.

    Returns:
        axis_angle (B, 3) in radians and translation (B, 3) in metres.
    """
    _check_last_dims("transform", transform, (4, 4))
    return matrix_to_axis_angle(transform[..., :3, :3]), transform[..., :3, 3]


def invert_transform(transform: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms in closed form, ``[R^T | -R^T t]``.

    A quarter turn about y and a metre forward, composed with its inverse, is the identity:

        >>> T = pose_vector_to_transform(
        ...     torch.tensor([[0.0, torch.pi / 2, 0.0]]), torch.tensor([[0.0, 0.0, 1.0]])
        ... )
        >>> torch.allclose(invert_transform(T) @ T, torch.eye(4), atol=1e-6)
        True

    Args:
        transform: (..., 4, 4) rigid transforms ``T_dst_src``.

    Returns:
        (..., 4, 4) transforms ``T_src_dst``.
    """
    _check_last_dims("transform", transform, (4, 4), batched=False)
    rotation_t = transform[..., :3, :3].transpose(-1, -2)
    translation = -rotation_t @ transform[..., :3, 3:]
    top = torch.cat([rotation_t, translation], dim=-1)
    return torch.cat([top, transform[..., 3:, :]], dim=-2)
