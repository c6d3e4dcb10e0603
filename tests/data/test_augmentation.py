"""Training augmentation: the flip mirrors the world exactly, the colour jitter only the input."""

from __future__ import annotations

import pytest
import torch

from continual_slam.data.augmentation import TripletAugmentation, flip_samples
from continual_slam.data.types import Triplet
from continual_slam.geometry.projection import backproject
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet

HEIGHT, WIDTH = 6, 10


def random_triplet(
    batch_size: int = 4, seed: int = 0, height: int = HEIGHT, width: int = WIDTH
) -> Triplet:
    """Random images and mask; the principal point is off-centre."""
    g = torch.Generator().manual_seed(seed)
    K = torch.tensor([[8.0, 0.0, 3.3], [0.0, 7.0, 2.6], [0.0, 0.0, 1.0]]).repeat(batch_size, 1, 1)
    images = [torch.rand(batch_size, 3, height, width, generator=g) for _ in range(3)]
    return Triplet(
        *images,
        K=K,
        distances_m=torch.ones(batch_size, 2),
        valid_mask=(torch.rand(batch_size, 1, height, width, generator=g) > 0.3).float(),
    )


def test_a_flipped_sample_is_the_image_of_the_mirrored_world():
    """Back-projecting the mirrored depth with the mirrored K gives the points with X negated
    (the principal point is off-centre, so keeping K would fail this)."""
    triplet = random_triplet(batch_size=2)
    flipped = flip_samples(triplet, torch.tensor([True, False]))
    depth = torch.rand(2, 1, HEIGHT, WIDTH) * 10 + 1
    points = backproject(depth, torch.linalg.inv(triplet.K))
    mirrored = backproject(depth.flip(-1), torch.linalg.inv(flipped.K))
    expected = points[0].flip(1) * torch.tensor([-1.0, 1.0, 1.0])
    torch.testing.assert_close(mirrored[0], expected)
    torch.testing.assert_close(flipped.K[1], triplet.K[1])
    for name in ("earlier", "target", "later", "valid_mask"):
        torch.testing.assert_close(getattr(flipped, name)[0], getattr(triplet, name)[0].flip(-1))
        torch.testing.assert_close(getattr(flipped, name)[1], getattr(triplet, name)[1])


def test_zero_probabilities_change_nothing():
    triplet = random_triplet()
    augmented = TripletAugmentation(flip_probability=0.0, colour_jitter_probability=0.0)(
        triplet, torch.Generator().manual_seed(0)
    )
    assert augmented.loss_input is triplet and augmented.network_input is triplet


def test_colour_jitter_changes_only_the_network_input_with_one_draw_per_sample():
    triplet = random_triplet()
    same_frames = Triplet(
        triplet.target, triplet.target.clone(), triplet.target.clone(), triplet.K,
        triplet.distances_m,
    )  # fmt: skip
    augmentation = TripletAugmentation(flip_probability=0.0, colour_jitter_probability=1.0)
    augmented = augmentation(same_frames, torch.Generator().manual_seed(3))
    assert augmented.loss_input is same_frames
    seen = augmented.network_input
    torch.testing.assert_close(seen.earlier, seen.target)  # the same draw for all three frames
    torch.testing.assert_close(seen.later, seen.target)
    changed = (seen.target - same_frames.target).abs().amax(dim=(1, 2, 3))
    assert bool((changed > 1e-3).all()), changed  # a different draw for every sample
    assert float(seen.target.min()) >= 0.0 and float(seen.target.max()) <= 1.0


def test_the_same_seed_gives_the_same_augmentation_and_half_the_samples_flip():
    triplet = random_triplet(batch_size=400)
    first = TripletAugmentation()(triplet, torch.Generator().manual_seed(7))
    second = TripletAugmentation()(triplet, torch.Generator().manual_seed(7))
    torch.testing.assert_close(first.network_input.target, second.network_input.target)
    flipped = (first.loss_input.K[:, 0, 2] != triplet.K[:, 0, 2]).float().mean()
    jittered = (first.network_input.target != first.loss_input.target).flatten(1).any(1)
    assert 0.4 < float(flipped) < 0.6 and 0.4 < float(jittered.float().mean()) < 0.6


@pytest.mark.parametrize(
    "kwargs",
    [{"flip_probability": 1.5}, {"colour_jitter_probability": -0.1}, {"brightness": 1.0},
     {"hue": 0.6}],
)  # fmt: skip
def test_out_of_range_options_are_refused(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        TripletAugmentation(**kwargs)


def test_forward_triplet_feeds_the_network_input_and_scores_the_loss_input():
    torch.manual_seed(0)
    depth_net, pose_net = DepthNet().eval(), PoseNet().eval()
    loss = SelfSupervisedLoss()
    triplet = random_triplet(batch_size=1, height=32, width=64)
    other = random_triplet(batch_size=1, seed=1, height=32, width=64)

    def run(loss_input, network_input=None):
        with torch.no_grad():  # the loss's tie-breaking noise from one seed each time
            return forward_triplet(
                depth_net, pose_net, loss, loss_input, torch.Generator().manual_seed(0),
                network_input=network_input,
            )  # fmt: skip

    plain, same = run(triplet), run(triplet, network_input=triplet)
    mixed, other_alone = run(triplet, network_input=other), run(other)
    torch.testing.assert_close(same.terms.total, plain.terms.total)
    torch.testing.assert_close(mixed.depth.disparities[0], other_alone.depth.disparities[0])
    torch.testing.assert_close(mixed.T_prev_cur, other_alone.T_prev_cur)
    assert not torch.allclose(mixed.terms.total, other_alone.terms.total)
