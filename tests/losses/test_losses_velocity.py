import pytest
import torch

from continual_slam.losses import velocity_loss


def test_zero_when_norm_equals_distance():
    translations = torch.tensor([[[3.0, 0.0, 4.0], [0.0, -1.0, 0.0]]])
    assert velocity_loss(translations, torch.tensor([[5.0, 1.0]])).item() == 0.0


TRANSLATIONS = torch.tensor([[[3.0, 0.0, 4.0], [0.0, 0.0, 1.0]], [[0.0, 0.0, 2.0], [1.0, 0, 0]]])
DISTANCES = torch.tensor([[4.0, 1.5], [2.0, 0.25]])


def test_mean_of_absolute_differences_over_sources_by_default():
    # The authors' reduction: the per-source terms divided by the number of sources.
    loss = velocity_loss(TRANSLATIONS, DISTANCES)
    torch.testing.assert_close(loss, torch.tensor([(1.0 + 0.5) / 2, (0.0 + 0.75) / 2]))


def test_sum_reduction_adds_the_sources():
    loss = velocity_loss(TRANSLATIONS, DISTANCES, reduction="sum")
    torch.testing.assert_close(loss, torch.tensor([1.0 + 0.5, 0.0 + 0.75]))


def test_unknown_reduction_raises():
    with pytest.raises(ValueError, match="velocity reduction"):
        velocity_loss(TRANSLATIONS, DISTANCES, reduction="max")


def test_gradient_points_along_translation():
    translations = torch.tensor([[[0.0, 0.0, 2.0]]], requires_grad=True)
    velocity_loss(translations, torch.tensor([[1.0]])).sum().backward()
    torch.testing.assert_close(translations.grad, torch.tensor([[[0.0, 0.0, 1.0]]]))


def test_shape_mismatch_raises():
    with pytest.raises(ValueError):
        velocity_loss(torch.zeros(2, 2, 3), torch.zeros(2, 3))
