import pytest
import torch

from continual_slam.losses import velocity_loss


def test_zero_when_norm_equals_distance():
    translations = torch.tensor([[[3.0, 0.0, 4.0], [0.0, -1.0, 0.0]]])
    assert velocity_loss(translations, torch.tensor([[5.0, 1.0]])).item() == 0.0


def test_sum_of_absolute_differences_over_sources():
    translations = torch.tensor(
        [[[3.0, 0.0, 4.0], [0.0, 0.0, 1.0]], [[0.0, 0.0, 2.0], [1.0, 0, 0]]]
    )
    distances = torch.tensor([[4.0, 1.5], [2.0, 0.25]])
    loss = velocity_loss(translations, distances)
    torch.testing.assert_close(loss, torch.tensor([1.0 + 0.5, 0.0 + 0.75]))


def test_gradient_points_along_translation():
    translations = torch.tensor([[[0.0, 0.0, 2.0]]], requires_grad=True)
    velocity_loss(translations, torch.tensor([[1.0]])).sum().backward()
    torch.testing.assert_close(translations.grad, torch.tensor([[[0.0, 0.0, 1.0]]]))


def test_shape_mismatch_raises():
    with pytest.raises(ValueError):
        velocity_loss(torch.zeros(2, 2, 3), torch.zeros(2, 3))
