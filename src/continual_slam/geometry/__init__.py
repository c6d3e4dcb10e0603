"""Pose parameterisation and pinhole warping (kornia based)."""

from continual_slam.geometry.projection import (
    backproject,
    disparity_to_depth,
    pixels_to_grid,
    project,
    reproject,
    reproject_to_grid,
    rescale_intrinsics,
    sample_grid,
    sample_image,
    warp_image,
)
from continual_slam.geometry.transforms import (
    axis_angle_to_matrix,
    invert_transform,
    matrix_to_axis_angle,
    pose_vector_to_transform,
    transform_to_pose_vector,
)

__all__ = [
    "axis_angle_to_matrix",
    "backproject",
    "disparity_to_depth",
    "invert_transform",
    "matrix_to_axis_angle",
    "pixels_to_grid",
    "pose_vector_to_transform",
    "project",
    "reproject",
    "reproject_to_grid",
    "rescale_intrinsics",
    "sample_grid",
    "sample_image",
    "transform_to_pose_vector",
    "warp_image",
]
