"""Photometric error: SSIM dissimilarity plus L1 (Monodepth2 / paper eq. L_sim).

SSIM uses a 3x3 Gaussian window (sigma 1.5, weights about 0.31, 0.38, 0.31 per axis) with
reflected borders (torch ``"reflect"``, like Monodepth2's ``ReflectionPad2d(1)``), C1 = 0.01^2,
C2 = 0.03^2 for images in [0, 1] and no denominator epsilon: ``kornia.metrics.ssim(x, y, 3,
eps=0.0)``'s definition. Monodepth2 uses a uniform 3x3 average-pool window instead, so values
differ slightly (up to a few 1e-2 on noise, far less on smooth images).

The window is applied as two 3-tap passes of shifted adds rather than kornia's depthwise
convolutions, which oneDNN runs slowly on CPU with gradients (about 4x slower forward and
backward at 192x640), and the local moments of the fixed image of a comparison (the target)
can be computed once and shared by every warped source, scale and update cycle
(:func:`ssim_reference`). tests/losses/test_losses_photometric.py pins the result to
``kornia.metrics.ssim`` (float64, 1e-12) and the closed-form gradient to autograd's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

#: per-axis weights of the 3x3 Gaussian window (sigma 1.5): side, centre, side
_SIDE_RAW = math.exp(-1.0 / (2.0 * 1.5**2))
_SIDE = _SIDE_RAW / (1.0 + 2.0 * _SIDE_RAW)
_CENTRE = 1.0 / (1.0 + 2.0 * _SIDE_RAW)
_C1 = 0.01**2
_C2 = 0.03**2


def _window_pass(image: torch.Tensor, dim: int, adjoint: bool) -> torch.Tensor:
    """The 3-tap window along `dim` (-2 or -1) of (B, C, H, W), borders reflected.

    Inside, ``centre x[i] + side (x[i-1] + x[i+1])``; at a border the missing neighbour is the
    reflected one, ``x[1]`` for ``x[-1]``, which adds ``side x[1]`` to output 0. The adjoint
    (the pass is linear, so its gradient) adds ``side g[0]`` to output 1 instead. Both write
    into one fresh tensor, no padded copy: a fresh full-size tensor costs more here than the
    arithmetic on it.
    """
    size = image.shape[dim]
    out = torch.mul(image, _CENTRE)
    out.narrow(dim, 1, size - 1).add_(image.narrow(dim, 0, size - 1), alpha=_SIDE)
    out.narrow(dim, 0, size - 1).add_(image.narrow(dim, 1, size - 1), alpha=_SIDE)
    if adjoint:
        out.narrow(dim, 1, 1).add_(image.narrow(dim, 0, 1), alpha=_SIDE)
        out.narrow(dim, size - 2, 1).add_(image.narrow(dim, size - 1, 1), alpha=_SIDE)
    else:
        out.narrow(dim, 0, 1).add_(image.narrow(dim, 1, 1), alpha=_SIDE)
        out.narrow(dim, size - 1, 1).add_(image.narrow(dim, size - 2, 1), alpha=_SIDE)
    return out


def gaussian_blur_3x3(image: torch.Tensor) -> torch.Tensor:
    """The 3x3 Gaussian window's weighted mean around every pixel, borders reflected.

    Args:
        image: (B, C, H, W), H and W at least 2.

    Returns:
        (B, C, H, W).
    """
    if min(image.shape[-2:]) < 2:
        raise ValueError(f"the 3x3 window needs H and W >= 2, got {tuple(image.shape)}")
    return _window_pass(_window_pass(image, -2, adjoint=False), -1, adjoint=False)


def _gaussian_blur_3x3_adjoint(grad: torch.Tensor) -> torch.Tensor:
    """The gradient w.r.t. the image of ``sum(grad * gaussian_blur_3x3(image))``, (B, C, H, W)."""
    return _window_pass(_window_pass(grad, -1, adjoint=True), -2, adjoint=True)


@dataclass(frozen=True)
class SSIMReference:
    """Local moments of the fixed image x of SSIM comparisons, computed once.

    image: (B, C, H, W) x; mean: its windowed mean; variance: its windowed variance.
    """

    image: torch.Tensor
    mean: torch.Tensor
    variance: torch.Tensor


def ssim_reference(x: torch.Tensor) -> SSIMReference:
    """The moments of `x` that every SSIM comparison with it needs.

    Args:
        x: (B, C, H, W) image in [0, 1].
    """
    mean = gaussian_blur_3x3(x)
    return SSIMReference(x, mean, gaussian_blur_3x3(x * x) - mean * mean)


def _ssim_parts(
    x: torch.Tensor, mean_x: torch.Tensor, variance_x: torch.Tensor, y: torch.Tensor
) -> tuple[torch.Tensor, ...]:
    """mean_y and SSIM's factors: ``SSIM = a1 * a2 / (b1 * b2)``, all (B, C, H, W).

    The in-place steps overwrite only tensors that no gradient formula reads, so autograd can
    record this too.
    """
    mean_y = gaussian_blur_3x3(y)
    variance_y = gaussian_blur_3x3(y * y).addcmul_(mean_y, mean_y, value=-1.0)
    covariance = gaussian_blur_3x3(x * y).addcmul_(mean_x, mean_y, value=-1.0)
    a1 = torch.mul(mean_x, mean_y).mul_(2.0).add_(_C1)
    a2 = covariance.mul_(2.0).add_(_C2)
    b1 = torch.mul(mean_x, mean_x).addcmul_(mean_y, mean_y).add_(_C1)
    b2 = variance_y.add_(variance_x).add_(_C2)
    return mean_y, a1, a2, b1, b2


def _dissimilarity(ssim_map: torch.Tensor) -> torch.Tensor:
    return ((1.0 - ssim_map) / 2.0).clamp(0.0, 1.0).mean(dim=1, keepdim=True)


class _SSIMDissimilarity(torch.autograd.Function):
    """`ssim_dissimilarity` for a fixed x, with its gradient w.r.t. y written out: three
    window adjoints instead of autograd's record of some fifty full-size operations."""

    @staticmethod
    def forward(ctx, x, mean_x, variance_x, y):  # noqa: D102 (see ssim_dissimilarity)
        mean_y, a1, a2, b1, b2 = _ssim_parts(x, mean_x, variance_x, y)
        ssim_map = a1 * a2 / (b1 * b2)
        ctx.save_for_backward(x, mean_x, y, mean_y, a1, a2, b1, b2, ssim_map)
        return _dissimilarity(ssim_map)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):  # noqa: D102
        x, mean_x, y, mean_y, a1, a2, b1, b2, ssim_map = ctx.saved_tensors
        half_dissimilarity = torch.rsub(ssim_map, 1.0).mul_(0.5)
        unclamped = (half_dissimilarity >= 0.0).logical_and_(half_dissimilarity <= 1.0)
        grad_ssim = torch.mul(unclamped, grad).mul_(-0.5 / x.shape[1])
        grad_over_b = torch.mul(b1, b2).reciprocal_().mul_(grad_ssim)
        grad_a1 = grad_over_b * a2
        grad_a2 = grad_over_b.mul_(a1)
        minus_grad_times_ssim = grad_ssim.mul_(ssim_map).neg_()
        grad_b1 = minus_grad_times_ssim / b1
        grad_b2 = minus_grad_times_ssim.div_(b2)
        # a1, b1 hold mean_y; b2 holds E[y^2] - mean_y^2; a2 holds 2 (E[xy] - mean_x mean_y)
        grad_mean_y = grad_a1.sub_(grad_a2).mul_(mean_x)
        grad_mean_y.add_(grad_b1.sub_(grad_b2).mul_(mean_y)).mul_(2.0)
        grad_y = _gaussian_blur_3x3_adjoint(grad_mean_y)
        grad_y.addcmul_(y, _gaussian_blur_3x3_adjoint(grad_b2), value=2.0)
        grad_y.addcmul_(x, _gaussian_blur_3x3_adjoint(grad_a2), value=2.0)
        return None, None, None, grad_y


def ssim_dissimilarity(
    x: torch.Tensor, y: torch.Tensor, reference: SSIMReference | None = None
) -> torch.Tensor:
    """Per-pixel structural dissimilarity ``(1 - SSIM) / 2``, clamped to [0, 1], channel mean.

    With a denominator epsilon of 0 (as in Monodepth2) identical images give exactly 0. When x
    and its moments take no gradient (a target image), the gradient w.r.t. y is computed in
    closed form; otherwise autograd records the formula.

    Args:
        x: (B, C, H, W) image in [0, 1].
        y: (B, C, H, W) image in [0, 1].
        reference: ``ssim_reference(x)``, computed here when None.

    Returns:
        (B, 1, H, W) dissimilarity in [0, 1].
    """
    if x.shape != y.shape:
        raise ValueError(f"x {tuple(x.shape)} and y {tuple(y.shape)} differ")
    if reference is None:
        reference = ssim_reference(x)
    elif reference.image.shape != x.shape:
        raise ValueError(
            f"reference of shape {tuple(reference.image.shape)} for x {tuple(x.shape)}"
        )
    mean_x, variance_x = reference.mean, reference.variance
    if x.requires_grad or mean_x.requires_grad or variance_x.requires_grad:
        _, a1, a2, b1, b2 = _ssim_parts(x, mean_x, variance_x, y)
        return _dissimilarity(a1 * a2 / (b1 * b2))
    return _SSIMDissimilarity.apply(x, mean_x, variance_x, y)


def photometric_error(
    target: torch.Tensor,
    prediction: torch.Tensor,
    alpha: float = 0.85,
    reference: SSIMReference | None = None,
) -> torch.Tensor:
    """Per-pixel ``alpha * SSIM dissimilarity + (1 - alpha) * mean_c |target - prediction|``.

    Args:
        target: (B, 3, H, W) image in [0, 1].
        prediction: (B, 3, H, W) reconstructed image in [0, 1].
        alpha: weight of the SSIM term.
        reference: ``ssim_reference(target)``, to share between predictions; None computes it.

    Returns:
        (B, 1, H, W) error.
    """
    if target.shape != prediction.shape:
        raise ValueError(
            f"target {tuple(target.shape)} and prediction {tuple(prediction.shape)} differ"
        )
    l1 = (target - prediction).abs().mean(dim=1, keepdim=True)
    return alpha * ssim_dissimilarity(target, prediction, reference) + (1.0 - alpha) * l1
