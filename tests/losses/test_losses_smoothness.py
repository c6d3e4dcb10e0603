import pytest
import torch
import torch.nn.functional as F

from continual_slam.losses import edge_aware_smoothness


def step_disparity(column: int, height: int = 32, width: int = 96) -> torch.Tensor:
    disparity = torch.full((1, 1, height, width), 0.2, dtype=torch.float64)
    disparity[..., column:] = 0.6
    return disparity


def edge_image(column: int, height: int = 32, width: int = 96) -> torch.Tensor:
    image = torch.full((1, 3, height, width), 0.05, dtype=torch.float64)
    image[..., column:] = 0.95
    return image


def test_constant_disparity_costs_nothing():
    image = torch.rand(2, 3, 32, 96)
    assert edge_aware_smoothness(torch.full((2, 1, 32, 96), 0.3), image).abs().max() == 0


def test_hand_computed_value():
    disparity = torch.tensor([[[[1.0, 2.0, 3.0], [1.0, 1.0, 4.0]]]], dtype=torch.float64)
    image = torch.zeros(1, 3, 2, 3, dtype=torch.float64)
    image[..., 2] = 1.0  # a vertical edge between columns 1 and 2
    normalised = disparity / disparity.mean()
    e = torch.exp(torch.tensor(-1.0, dtype=torch.float64))
    dx = (normalised[..., 1:] - normalised[..., :-1]).abs()
    smooth_x = (dx[..., 0, 0] + dx[..., 0, 1] * e + dx[..., 1, 0] + dx[..., 1, 1] * e) / 4
    smooth_y = (normalised[..., 1, :] - normalised[..., 0, :]).abs().mean()
    torch.testing.assert_close(
        edge_aware_smoothness(disparity, image), (smooth_x + smooth_y).reshape(1)
    )


def test_disparity_step_is_cheaper_on_an_image_edge():
    on_edge = edge_aware_smoothness(step_disparity(48), edge_image(48))
    off_edge = edge_aware_smoothness(step_disparity(20), edge_image(48))
    flat_image = edge_aware_smoothness(step_disparity(48), torch.full((1, 3, 32, 96), 0.5).double())
    assert on_edge < 0.6 * off_edge
    assert on_edge < 0.6 * flat_image


def test_per_sample_values_do_not_depend_on_the_batch():
    # The authors' code flattened the batch before a per-sample loop and scored single pixels.
    generator = torch.Generator().manual_seed(0)
    disparity = torch.cat(
        [step_disparity(30), torch.rand(1, 1, 32, 96, generator=generator).double()]
    )
    image = torch.cat([edge_image(30), torch.rand(1, 3, 32, 96, generator=generator).double()])
    batched = edge_aware_smoothness(disparity, image)
    assert batched.shape == (2,)
    for i in range(2):
        torch.testing.assert_close(
            edge_aware_smoothness(disparity[i : i + 1], image[i : i + 1]), batched[i : i + 1]
        )
    assert not torch.allclose(batched[0], batched[1])


def test_invariant_to_disparity_scale():
    generator = torch.Generator().manual_seed(1)
    disparity = 0.05 + torch.rand(2, 1, 37, 101, generator=generator, dtype=torch.float64)
    image = torch.rand(2, 3, 37, 101, generator=generator, dtype=torch.float64)
    torch.testing.assert_close(
        edge_aware_smoothness(5.0 * disparity, image), edge_aware_smoothness(disparity, image)
    )


def test_mean_normalisation_is_not_detached():
    # A scale-invariant function has a gradient orthogonal to its input (Euler); with a detached
    # mean the gradient would have a component along the disparity.
    generator = torch.Generator().manual_seed(2)
    disparity = 0.05 + torch.rand(1, 1, 16, 24, generator=generator, dtype=torch.float64)
    disparity.requires_grad_(True)
    image = torch.rand(1, 3, 16, 24, generator=generator, dtype=torch.float64)
    loss = edge_aware_smoothness(disparity, image).sum()
    loss.backward()
    assert disparity.grad.abs().sum() > 0
    # Not exactly 0 only because of the 1e-7 guard added to the mean.
    assert (disparity.grad * disparity).sum().abs() < 1e-5 * loss.detach()


def test_image_is_resized_to_the_disparity():
    generator = torch.Generator().manual_seed(3)
    disparity = torch.rand(2, 1, 16, 48, generator=generator)
    image = torch.rand(2, 3, 32, 96, generator=generator)
    resized = F.interpolate(
        image, size=(16, 48), mode="bilinear", align_corners=False, antialias=True
    )
    torch.testing.assert_close(
        edge_aware_smoothness(disparity, image), edge_aware_smoothness(disparity, resized)
    )


def test_rejects_multichannel_disparity():
    with pytest.raises(ValueError):
        edge_aware_smoothness(torch.rand(1, 2, 8, 8), torch.rand(1, 3, 8, 8))
