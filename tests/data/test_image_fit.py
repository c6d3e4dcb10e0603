"""ImageFit: the fitted image and the fitted intrinsics describe the same rays."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from continual_slam.data.resize import ImageFit

K_NATIVE = torch.tensor(
    [[40.0, 0.0, 29.5], [0.0, 38.0, 13.25], [0.0, 0.0, 1.0]], dtype=torch.float64
)
NATIVE = (24, 60)  # (height, width)


def _ramp(native_size) -> np.ndarray:
    """A linear ramp f(u, v) = 3 u + 5 v + 7: resampling it is exact away from the borders."""
    v, u = np.mgrid[0 : native_size[0], 0 : native_size[1]].astype(np.float32)
    return 3 * u + 5 * v + 7


def _expected(fit: ImageFit, K_fit: torch.Tensor) -> np.ndarray:
    """f at the native pixel that each fitted pixel's ray goes through."""
    height, width = fit.size
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    pixels = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K_fit.numpy()).T
    native = pixels @ K_NATIVE.numpy().T
    return 3 * native[..., 0] + 5 * native[..., 1] + 7


@pytest.mark.parametrize("policy", ["resize", "crop"])
@pytest.mark.parametrize("size", [(48, 120), (48, 80), (96, 160), (12, 30), (12, 20)])
def test_fitted_pixels_lie_on_the_rays_of_the_fitted_intrinsics(policy, size):
    fit = ImageFit(NATIVE, size, policy)
    K_fit = fit.intrinsics(K_NATIVE)
    image = fit.image(_ramp(NATIVE))
    assert image.shape == size
    expected = _expected(fit, K_fit)
    border = 2
    interior = (slice(border, -border), slice(border, -border))
    np.testing.assert_allclose(image[interior], expected[interior], atol=1e-3)


def test_crop_keeps_the_aspect_ratio_and_centres_the_window():
    fit = ImageFit((100, 400), (50, 100), "crop")  # native 4:1, target 2:1
    assert fit.crop_box == (0, 100, 100, 200)
    fit = ImageFit((400, 100), (50, 100), "crop")  # native 1:4, target 2:1
    assert fit.crop_box == (175, 0, 50, 100)
    assert ImageFit((100, 400), (50, 100), "resize").crop_box == (0, 0, 100, 400)


@settings(max_examples=50, deadline=None)
@given(
    native=st.tuples(st.integers(1, 2000), st.integers(1, 2000)),
    size=st.tuples(st.integers(1, 800), st.integers(1, 800)),
)
def test_crop_box_lies_inside_the_native_image(native, size):
    y0, x0, height, width = ImageFit(native, size, "crop").crop_box
    assert 0 <= y0 and 0 <= x0 and height >= 1 and width >= 1
    assert y0 + height <= native[0] and x0 + width <= native[1]


def test_depth_is_resampled_without_blending():
    depth = np.full(NATIVE, 5.0, np.float32)
    depth[:, NATIVE[1] // 2 :] = np.inf
    fitted = ImageFit(NATIVE, (20, 30), "crop").image(depth, nearest=True)
    assert set(np.unique(fitted)) <= {5.0, np.inf}


def test_bad_policy_and_sizes_are_refused():
    with pytest.raises(ValueError, match="resize policy"):
        ImageFit(NATIVE, (10, 10), "stretch")
    with pytest.raises(ValueError, match="positive"):
        ImageFit(NATIVE, (0, 10))
    with pytest.raises(ValueError, match="expects"):
        ImageFit(NATIVE, (10, 10)).image(np.zeros((5, 5), np.float32))
