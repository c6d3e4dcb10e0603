import pytest
import torch

from continual_slam.losses import min_reprojection_loss


def hand_made():
    # One sample, two sources, a 2x2 image.
    reprojection = torch.tensor([[[[0.1, 0.5], [0.3, 0.9]], [[0.2, 0.4], [0.6, 0.7]]]])
    identity = torch.tensor([[[[0.5, 0.3], [0.8, 0.9]], [[0.6, 0.35], [0.9, 0.6]]]])
    minimum = torch.tensor([[[[0.1, 0.4], [0.3, 0.7]]]])
    mask = torch.tensor([[[[True, False], [True, False]]]])  # min identity: 0.5 0.3 / 0.8 0.6
    return reprojection, identity, minimum, mask


def test_per_pixel_minimum_and_automask():
    reprojection, identity, minimum, mask = hand_made()
    loss, automask = min_reprojection_loss(reprojection, identity)
    assert automask.dtype == torch.bool and automask.shape == (1, 1, 2, 2)
    assert torch.equal(automask, mask)
    # Masked pixels contribute 0; the mean is over all four pixels.
    torch.testing.assert_close(loss, torch.tensor([(0.1 + 0.3) / 4]))


def test_without_identity_errors_everything_counts():
    reprojection, _, minimum, _ = hand_made()
    loss, automask = min_reprojection_loss(reprojection, None)
    assert automask.all()
    torch.testing.assert_close(loss, minimum.mean(dim=(1, 2, 3)))


def test_valid_mask():
    reprojection, identity, _, _ = hand_made()
    loss, _ = min_reprojection_loss(reprojection, identity, valid_mask=torch.zeros(1, 1, 2, 2))
    assert loss.item() == 0.0
    keep_first_row = torch.tensor([[[[1.0, 1.0], [0.0, 0.0]]]])
    loss, _ = min_reprojection_loss(reprojection, identity, valid_mask=keep_first_row.bool())
    torch.testing.assert_close(loss, torch.tensor([0.1 / 4]))


def test_noise_breaks_ties_reproducibly():
    errors = torch.full((2, 2, 16, 16), 0.5)
    masks = []
    for _ in range(2):
        generator = torch.Generator().manual_seed(7)
        _, automask = min_reprojection_loss(errors, errors.clone(), generator=generator)
        masks.append(automask)
    assert torch.equal(masks[0], masks[1])
    fraction = masks[0].float().mean()
    assert 0.1 < fraction < 0.9  # ties go either way, not all to one side
    _, no_noise = min_reprojection_loss(errors, errors.clone(), identity_noise_std=0.0)
    assert not no_noise.any()  # strict inequality: an exact tie is masked


def test_per_sample_losses_are_independent():
    generator = torch.Generator().manual_seed(0)
    reprojection = torch.rand(3, 2, 8, 8, generator=generator)
    identity = torch.rand(3, 2, 8, 8, generator=generator)
    loss, _ = min_reprojection_loss(reprojection, identity, identity_noise_std=0.0)
    assert loss.shape == (3,)
    for i in range(3):
        alone, _ = min_reprojection_loss(reprojection[i : i + 1], identity[i : i + 1], 0.0)
        torch.testing.assert_close(alone, loss[i : i + 1])


def test_shape_mismatch_raises():
    with pytest.raises(ValueError):
        min_reprojection_loss(torch.rand(1, 2, 4, 4), torch.rand(1, 3, 4, 4))
