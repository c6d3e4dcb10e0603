import math

import kornia
import pytest
import torch
import torch.nn.functional as F
from kornia.metrics import ssim as kornia_ssim

from continual_slam.losses import photometric_error, ssim_dissimilarity
from continual_slam.losses.photometric import (
    _gaussian_blur_3x3_adjoint,
    gaussian_blur_3x3,
    ssim_reference,
)


def windowed_dssim(x: torch.Tensor, y: torch.Tensor, window_1d: torch.Tensor) -> torch.Tensor:
    """(1 - SSIM) / 2 with a separable 3x3 window and 1-pixel reflection padding, channel mean."""
    channels = x.shape[1]
    kernel = (window_1d[:, None] * window_1d[None, :]).to(x).expand(channels, 1, 3, 3)

    def blur(image):
        return F.conv2d(F.pad(image, (1, 1, 1, 1), mode="reflect"), kernel, groups=channels)

    mu_x, mu_y = blur(x), blur(y)
    sigma_x = blur(x * x) - mu_x**2
    sigma_y = blur(y * y) - mu_y**2
    sigma_xy = blur(x * y) - mu_x * mu_y
    c1, c2 = 0.01**2, 0.03**2
    ssim = ((2 * mu_x * mu_y + c1) * (2 * sigma_xy + c2)) / (
        (mu_x**2 + mu_y**2 + c1) * (sigma_x + sigma_y + c2)
    )
    return ((1 - ssim) / 2).clamp(0, 1).mean(dim=1, keepdim=True)


MONODEPTH2_WINDOW = torch.full((3,), 1.0 / 3.0, dtype=torch.float64)  # 3x3 average pool
_gauss = torch.tensor([math.exp(-1 / 4.5), 1.0, math.exp(-1 / 4.5)], dtype=torch.float64)
GAUSSIAN_WINDOW = _gauss / _gauss.sum()  # sigma 1.5, 3 taps


def image_pairs():
    generator = torch.Generator().manual_seed(0)
    x = torch.rand(2, 3, 32, 96, generator=generator, dtype=torch.float64)
    noisy = (x + 0.1 * torch.randn(x.shape, generator=generator, dtype=x.dtype)).clamp(0, 1)
    unrelated = torch.rand(x.shape, generator=generator, dtype=x.dtype)
    return {"noisy": (x, noisy), "unrelated": (x, unrelated)}


def test_identical_images_have_zero_error():
    image = torch.rand(2, 3, 37, 101)
    assert ssim_dissimilarity(image, image).abs().max() < 1e-6
    assert photometric_error(image, image).abs().max() < 1e-6
    flat = torch.zeros(1, 3, 8, 8)
    assert photometric_error(flat, flat).abs().max() < 1e-6


def test_ssim_is_gaussian_window_with_reflection_padding():
    # Pins down what kornia computes, borders included.
    for x, y in image_pairs().values():
        torch.testing.assert_close(
            ssim_dissimilarity(x, y), windowed_dssim(x, y, GAUSSIAN_WINDOW), atol=1e-7, rtol=0
        )


def test_ssim_close_to_monodepth2_average_pool_but_not_identical(plane_scene, rigid_transform):
    # Measured: max differences about 0.014 (noise), 0.045 (unrelated images), 0.02 (rendered
    # views), mean differences below 0.01.
    scene = plane_scene(32, 96, batch=2)
    target, _ = scene.render()
    source, _ = scene.render(rigid_transform(1.0, 0.0, (0.1, 0.0, 0.3), batch=2))
    pairs = {**image_pairs(), "rendered": (target, source)}
    for name, (x, y) in pairs.items():
        difference = (ssim_dissimilarity(x, y) - windowed_dssim(x, y, MONODEPTH2_WINDOW)).abs()
        assert difference.max() < 0.05, name
        assert difference.mean() < 0.01, name
        assert difference.max() > 1e-3, name


def test_photometric_error_combines_ssim_and_l1():
    x, y = image_pairs()["noisy"]
    expected = 0.85 * ssim_dissimilarity(x, y) + 0.15 * (x - y).abs().mean(dim=1, keepdim=True)
    error = photometric_error(x, y)
    assert error.shape == (2, 1, 32, 96)
    torch.testing.assert_close(error, expected)
    torch.testing.assert_close(photometric_error(x, y, alpha=0.0), (x - y).abs().mean(1, True))


def test_ssim_range_and_gradient():
    x, y = image_pairs()["unrelated"]
    y = y.clone().requires_grad_(True)
    dissimilarity = ssim_dissimilarity(x, y)
    assert dissimilarity.min() >= 0 and dissimilarity.max() <= 1
    dissimilarity.mean().backward()
    assert torch.isfinite(y.grad).all() and y.grad.abs().sum() > 0


def test_ssim_equals_kornia_window_3_without_epsilon():
    for x, y in image_pairs().values():
        expected = ((1 - kornia_ssim(x, y, 3, max_val=1.0, eps=0.0)) / 2).clamp(0, 1).mean(1, True)
        torch.testing.assert_close(ssim_dissimilarity(x, y), expected, atol=1e-12, rtol=0)


def test_closed_form_gradient_equals_autograd_of_the_formula():
    # With a target that takes no gradient the closed-form backward runs; with one that does,
    # autograd records the formula. The gradients w.r.t. the prediction must agree.
    for x, y in image_pairs().values():
        weights = torch.rand(x.shape[0], 1, *x.shape[2:], dtype=x.dtype)
        closed_y = y.clone().requires_grad_(True)
        (weights * ssim_dissimilarity(x, closed_y)).sum().backward()
        traced_x, traced_y = x.clone().requires_grad_(True), y.clone().requires_grad_(True)
        (weights * ssim_dissimilarity(traced_x, traced_y)).sum().backward()
        torch.testing.assert_close(closed_y.grad, traced_y.grad, atol=1e-12, rtol=0)


def test_closed_form_gradient_passes_gradcheck():
    generator = torch.Generator().manual_seed(1)
    x = torch.rand(1, 3, 5, 7, generator=generator, dtype=torch.float64)
    y = torch.rand(1, 3, 5, 7, generator=generator, dtype=torch.float64, requires_grad=True)
    reference = ssim_reference(x)
    assert torch.autograd.gradcheck(lambda y: ssim_dissimilarity(x, y, reference), (y,))


def test_blur_adjoint_satisfies_the_dot_product_identity():
    # <blur(a), g> = <a, blur^T(g)> for every a and g, borders included (sides of 2 and 3 are
    # all border).
    generator = torch.Generator().manual_seed(2)
    for shape in [(2, 3, 6, 8), (1, 2, 2, 3), (1, 1, 3, 2)]:
        a = torch.rand(*shape, generator=generator, dtype=torch.float64)
        g = torch.rand(*shape, generator=generator, dtype=torch.float64)
        left = (gaussian_blur_3x3(a) * g).sum()
        right = (a * _gaussian_blur_3x3_adjoint(g)).sum()
        torch.testing.assert_close(left, right, atol=1e-12, rtol=0)
    # A constant image stays constant (weights sum to 1, reflected borders).
    flat = torch.full((1, 1, 4, 5), 0.3, dtype=torch.float64)
    torch.testing.assert_close(gaussian_blur_3x3(flat), flat)


def test_blur_equals_reflection_padded_gaussian_convolution():
    image = torch.rand(2, 3, 5, 7, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    expected = kornia.filters.gaussian_blur2d(image, (3, 3), (1.5, 1.5), border_type="reflect")
    torch.testing.assert_close(gaussian_blur_3x3(image), expected, atol=1e-12, rtol=0)
    with pytest.raises(ValueError, match="H and W >= 2"):
        gaussian_blur_3x3(torch.rand(1, 1, 1, 4))


def test_shared_reference_gives_the_same_error():
    x, y = image_pairs()["noisy"]
    reference = ssim_reference(x)
    torch.testing.assert_close(
        photometric_error(x, y, reference=reference), photometric_error(x, y)
    )
    with pytest.raises(ValueError, match="reference of shape"):
        ssim_dissimilarity(x[:1], y[:1], reference)
