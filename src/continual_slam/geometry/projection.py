"""Pinhole back-projection, projection and depth-based image warping (kornia based).

Pixel convention: integer pixel coordinates ``(u, v)`` are pixel centres (u = column, v = row),
so the image covers ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``. Sampling uses
``grid_sample(..., align_corners=False)`` and :func:`pixels_to_grid` normalises with the matching
half-pixel formula, so the identity pose maps every pixel exactly onto itself.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from kornia.geometry.camera import project_points
from kornia.geometry.conversions import convert_points_to_homogeneous
from kornia.geometry.grid import create_meshgrid


def backproject(depth: torch.Tensor, K_inv: torch.Tensor) -> torch.Tensor:
    """Camera-frame 3D point of every pixel, ``depth * K^-1 [u, v, 1]^T``.

    Args:
        depth: (B, 1, H, W) z-depth in metres.
        K_inv: (B, 3, 3) inverse intrinsics at the depth's resolution.

    Returns:
        (B, H, W, 3) points in the camera frame.
    """
    if depth.ndim != 4 or depth.shape[1] != 1:
        raise ValueError(f"depth must have shape (B, 1, H, W), got {tuple(depth.shape)}")
    height, width = depth.shape[-2:]
    pixels = create_meshgrid(
        height, width, normalized_coordinates=False, device=depth.device, dtype=depth.dtype
    )
    pixels_h = convert_points_to_homogeneous(pixels).reshape(1, height * width, 3)
    rays = (pixels_h @ K_inv.transpose(-1, -2)).reshape(-1, height, width, 3)
    return rays * depth.permute(0, 2, 3, 1)


def project(points_cam: torch.Tensor, K: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """Pixel coordinates of camera-frame points.

    Depth is clamped to at least ``eps`` before the division, so points at or behind the camera
    give finite (far off-image or meaningless) pixels; :func:`warp_image` flags them invalid.

    Args:
        points_cam: (B, H, W, 3) points in the camera frame.
        K: (B, 3, 3) intrinsics.
        eps: smallest depth used in the division.

    Returns:
        (B, H, W, 2) pixel coordinates (u, v).
    """
    if points_cam.ndim != 4 or points_cam.shape[-1] != 3:
        raise ValueError(f"points_cam must have shape (B, H, W, 3), got {tuple(points_cam.shape)}")
    points = torch.cat([points_cam[..., :2], points_cam[..., 2:].clamp(min=eps)], dim=-1)
    return project_points(points, K[:, None, None])


def pixels_to_grid(pixels: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Normalise pixel coordinates for ``grid_sample(..., align_corners=False)``.

    ``x_norm = (2 u + 1) / W - 1``: -1 and 1 are the outer pixel edges, pixel centre ``u`` lands
    exactly on the sample of column ``u``.

    Args:
        pixels: (B, H, W, 2) pixel coordinates (u, v).
        height: image height in pixels.
        width: image width in pixels.

    Returns:
        (B, H, W, 2) normalised coordinates (x, y).
    """
    size = pixels.new_tensor([width, height])
    return (2.0 * pixels + 1.0) / size - 1.0


def _folded_warp(
    depth_target: torch.Tensor, T_source_target: torch.Tensor, K: torch.Tensor, K_out: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The pieces of ``d (K_out R K^-1) [u, v, 1]^T + K_out t`` for every target pixel.

    Returns:
        depth (B, H*W), homography (B, 3, 3) ``K_out R K^-1``, offset (B, 1, 3) ``(K_out t)^T``
        and the target pixels (H*W, 3) ``[u, v, 1]``.
    """
    batch, _, height, width = depth_target.shape
    if depth_target.shape[1] != 1:
        raise ValueError(f"depth_target must be (B, 1, H, W), got {tuple(depth_target.shape)}")
    homography = K_out @ T_source_target[:, :3, :3] @ torch.linalg.inv(K)
    offset = (K_out @ T_source_target[:, :3, 3:]).transpose(-1, -2)
    pixels = create_meshgrid(
        height, width, normalized_coordinates=False, device=K.device, dtype=K.dtype
    )
    pixels_h = convert_points_to_homogeneous(pixels).reshape(height * width, 3)
    return depth_target.reshape(batch, height * width), homography, offset, pixels_h


def reproject(
    depth_target: torch.Tensor,
    T_source_target: torch.Tensor,
    K: torch.Tensor,
    eps: float = 1e-7,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where every target pixel, at its depth, lands in the source image.

    ``z_s [u_s, v_s, 1]^T = K (R d K^-1 [u, v, 1]^T + t)`` with ``(R, t) = T_source_target``,
    evaluated as ``d (K R K^-1) [u, v, 1]^T + K t``: one 3x3 product per sample on the pixel
    grid instead of back-projecting, transforming and projecting in turn. The source depth is
    clamped to at least ``eps`` before the division, as in :func:`project`.

    Args:
        depth_target: (B, 1, H, W) target z-depth in metres.
        T_source_target: (B, 4, 4) maps target-frame points to the source frame.
        K: (B, 3, 3) intrinsics at (H, W).
        eps: smallest depth used in the division.

    Returns:
        pixels (B, H, W, 2) source pixel coordinates (u, v), and depth_source (B, H, W).
    """
    batch, _, height, width = depth_target.shape
    depth, homography, offset, pixels_h = _folded_warp(depth_target, T_source_target, K, K)
    points = torch.addcmul(offset, pixels_h @ homography.transpose(-1, -2), depth.unsqueeze(-1))
    depth_source = points[..., 2:]
    pixels_source = points[..., :2] / depth_source.clamp(min=eps)
    return (
        pixels_source.reshape(batch, height, width, 2),
        depth_source.reshape(batch, height, width),
    )


class _PointsToGrid(torch.autograd.Function):
    """``grid = clamp(nan_to_num(c + (d q + o)_xy / max((d q + o)_z, eps)), -2, 2)`` with rays
    ``q = pixels_h H^T``, and its gradient w.r.t. d, H and o written out: a few passes over the
    (B, N, 3) points instead of autograd's record of the matrix product, the division and the
    clamps (one warp at 192x640, batch 2, forward and backward: about 20 -> 14 ms)."""

    @staticmethod
    def forward(ctx, depth, homography, offset, centre, pixels_h, eps):  # noqa: D102 (see above)
        rays = pixels_h @ homography.transpose(-1, -2)
        points = torch.addcmul(offset, rays, depth.unsqueeze(-1))
        depth_source = points[..., 2:]
        in_front = depth_source >= eps
        depth_clamped = depth_source.clamp(min=eps)
        ratio = points[..., :2] / depth_clamped
        grid = torch.add(ratio, centre)
        inside = (grid >= -2.0).logical_and_(grid <= 2.0)  # False for NaN and +-inf as well
        ctx.save_for_backward(depth, rays, ratio, depth_clamped, in_front, inside, pixels_h)
        return grid.nan_to_num_(nan=2.0).clamp_(-2.0, 2.0)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_grid):  # noqa: D102
        depth, rays, ratio, depth_clamped, in_front, inside, pixels_h = ctx.saved_tensors
        grad_xy = torch.mul(grad_grid, inside).div_(depth_clamped)
        grad_z = (grad_xy * ratio).sum(-1, keepdim=True).neg_().mul_(in_front)
        grad_points = torch.cat([grad_xy, grad_z], dim=-1)
        grad_depth = grad_homography = grad_offset = None
        if ctx.needs_input_grad[0]:
            grad_depth = (grad_points * rays).sum(-1)
        if ctx.needs_input_grad[1]:
            grad_homography = (grad_points * depth.unsqueeze(-1)).transpose(-1, -2) @ pixels_h
        if ctx.needs_input_grad[2]:
            grad_offset = grad_points.sum(dim=1, keepdim=True)
        return grad_depth, grad_homography, grad_offset, None, None, None


def reproject_to_grid(
    depth_target: torch.Tensor,
    T_source_target: torch.Tensor,
    K: torch.Tensor,
    eps: float = 1e-7,
) -> torch.Tensor:
    """:func:`reproject`'s source pixels as :func:`sample_grid` coordinates.

    Equal to :func:`pixels_to_grid` of the pixels up to rounding, with non-finite values set to 2
    and everything clamped to [-2, 2] (beyond [-1, 1] border padding samples the edge whatever
    the value). The normalisation's scale is folded into the 3x3 product, and the gradient
    w.r.t. the depth and the transform is computed in closed form.

    Args:
        depth_target: (B, 1, H, W) target z-depth in metres.
        T_source_target: (B, 4, 4) maps target-frame points to the source frame.
        K: (B, 3, 3) intrinsics at (H, W); the source image has the same size.
        eps: smallest source depth used in the division.

    Returns:
        (B, H, W, 2) normalised source coordinates (x, y) for ``grid_sample``.
    """
    batch, _, height, width = depth_target.shape
    # x_grid = (2 u + 1) / W - 1: the scale folded into K, the shift added after the division
    # (so that a point clamped behind the camera lands where reproject's pixels would).
    K_grid = K.new_tensor([2.0 / width, 2.0 / height, 1.0])[:, None] * K
    centre = K.new_tensor([1.0 / width - 1.0, 1.0 / height - 1.0])
    depth, homography, offset, pixels_h = _folded_warp(depth_target, T_source_target, K, K_grid)
    grid = _PointsToGrid.apply(depth, homography, offset, centre, pixels_h, eps)
    return grid.reshape(batch, height, width, 2)


def sample_grid(image: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of `image` at normalised coordinates, border padding (as in Monodepth2).

    Args:
        image: (B, C, H, W).
        grid: (B, H_out, W_out, 2) finite ``grid_sample`` coordinates (align_corners=False).

    Returns:
        (B, C, H_out, W_out).
    """
    return F.grid_sample(image, grid, mode="bilinear", padding_mode="border", align_corners=False)


def sample_image(image: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of `image` at pixel coordinates, border padding (as in Monodepth2).

    Args:
        image: (B, C, H, W).
        pixels: (B, H_out, W_out, 2) pixel coordinates (u, v) in `image`.

    Returns:
        (B, C, H_out, W_out).
    """
    height, width = image.shape[-2:]
    # grid_sample's CPU backward kernel indexes out of bounds on NaN coordinates and crashes
    # the process (a segmentation fault, seen with torch 2.14). Non-finite coordinates become an
    # off-image value instead; beyond [-1, 1] border padding samples the edge whatever the
    # value, so the clamp changes no finite result.
    grid = torch.nan_to_num(pixels_to_grid(pixels, height, width), nan=2.0).clamp(-2.0, 2.0)
    return sample_grid(image, grid)


def warp_image(
    image_source: torch.Tensor,
    depth_target: torch.Tensor,
    T_source_target: torch.Tensor,
    K: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Reconstruct the target view by sampling the source image (inverse warping).

    Target pixels are moved into the source view with their depth and ``T_source_target``
    (:func:`reproject`) and the source is sampled there bilinearly with border padding
    (:func:`sample_image`).

    Args:
        image_source: (B, C, H, W) source image.
        depth_target: (B, 1, H, W) target z-depth in metres.
        T_source_target: (B, 4, 4) maps target-frame points to the source frame.
        K: (B, 3, 3) intrinsics at (H, W).

    Returns:
        warped (B, C, H, W) source resampled into the target view, and valid (B, 1, H, W) bool:
        the point lies in front of the source camera and projects inside the source image.
    """
    batch, _, height, width = image_source.shape
    if depth_target.shape != (batch, 1, height, width):
        raise ValueError(
            f"depth_target {tuple(depth_target.shape)} must be (B, 1, H, W) matching "
            f"image_source {tuple(image_source.shape)}"
        )
    pixels, depth_source = reproject(depth_target, T_source_target, K)
    warped = sample_image(image_source, pixels)
    u, v = pixels.unbind(-1)
    valid = (
        torch.isfinite(pixels).all(dim=-1)
        & (depth_source > 0)
        & (u >= -0.5)
        & (u <= width - 0.5)
        & (v >= -0.5)
        & (v <= height - 0.5)
    )
    return warped, valid.unsqueeze(1)


def rescale_intrinsics(K: torch.Tensor, scale_x: float, scale_y: float) -> torch.Tensor:
    """Intrinsics of an image resized by ``(scale_x, scale_y)``.

    Pixel centres sit at integer coordinates (the convention of `project` and `pixels_to_grid`),
    so a resize maps u to (u + 0.5) * scale - 0.5: fx scales by scale_x and
    cx' = (cx + 0.5) * scale_x - 0.5, likewise fy and cy with scale_y. (Monodepth2 scales cx by
    scale_x alone, which is off by (scale - 1) / 2 pixels.)

    Halving a 32x96 image:

        >>> K = torch.tensor([[100.0, 0.0, 47.5], [0.0, 100.0, 15.5], [0.0, 0.0, 1.0]])
        >>> rescale_intrinsics(K, 0.5, 0.5).tolist()
        [[50.0, 0.0, 23.5], [0.0, 50.0, 7.5], [0.0, 0.0, 1.0]]

    Args:
        K: (B, 3, 3) or (3, 3) intrinsics.
        scale_x: new width / old width.
        scale_y: new height / old height.

    Returns:
        Intrinsics with the shape of ``K``.
    """
    scale = K.new_tensor(
        [[scale_x, 0.0, 0.5 * (scale_x - 1.0)], [0.0, scale_y, 0.5 * (scale_y - 1.0)], [0, 0, 1]]
    )
    return scale @ K


#: floor of the scaled disparity (1 / metres): depth never exceeds 1e6 m
MIN_DISPARITY = 1e-6


def disparity_to_depth(
    disparity: torch.Tensor, min_depth: float = 0.1, max_depth: float | None = None
) -> torch.Tensor:
    """Depth from a sigmoid disparity in [0, 1] (Monodepth2's scaling).

    The disparity is mapped linearly onto ``[1 / max_depth, 1 / min_depth]`` (``[0, 1 / min_depth]``
    without ``max_depth``, i.e. ``depth = min_depth / disparity``) and inverted. Without an upper
    bound a saturated sigmoid (disparity exactly 0 in float32, as the sky drives it) would give
    infinite depth and NaN downstream, so the scaled disparity is floored at MIN_DISPARITY.

    Args:
        disparity: (B, 1, H, W) network output in [0, 1].
        min_depth: depth in metres at disparity 1.
        max_depth: depth in metres at disparity 0; None for no upper bound.

    Returns:
        (B, 1, H, W) depth in metres.
    """
    min_disp = 0.0 if max_depth is None else 1.0 / max_depth
    max_disp = 1.0 / min_depth
    return 1.0 / (min_disp + (max_disp - min_disp) * disparity).clamp(min=MIN_DISPARITY)
