import pytest
import torch
import torch.nn.functional as F

from continual_slam.geometry import disparity_to_depth, pose_vector_to_transform, warp_image
from continual_slam.losses import (
    LossTerms,
    SelfSupervisedLoss,
    edge_aware_smoothness,
    identity_reprojection_errors,
    min_reprojection_loss,
    photometric_error,
)

MIN_DEPTH = 0.1


def disparity_pyramid(depth: torch.Tensor, num_scales: int = 4) -> list[torch.Tensor]:
    """The true disparity (inverse of disparity_to_depth without max_depth) at every scale."""
    disparity = MIN_DEPTH / depth
    height, width = depth.shape[-2:]
    pyramid = [disparity]
    for scale in range(1, num_scales):
        size = (height // 2**scale, width // 2**scale)
        pyramid.append(
            F.interpolate(
                disparity, size=size, mode="bilinear", align_corners=False, antialias=True
            )
        )
    return pyramid


def triplet(scene, rigid_transform, batch: int):
    """Target, previous and next views of the plane, camera driving forward ~0.5 m per frame."""
    target, depth = scene.render()
    T_prev_target = rigid_transform(1.0, 0.3, (0.03, 0.01, 0.5), batch)
    T_next_target = rigid_transform(-1.0, -0.2, (-0.02, 0.0, -0.45), batch)
    transforms = [T_prev_target, T_next_target]
    sources = [scene.render(T)[0] for T in transforms]
    translations = torch.stack([T[:, :3, 3] for T in transforms], dim=1)
    return target, depth, sources, transforms, translations


def run_loss(loss_fn, scene, target, sources, transforms, depth, translations, **kwargs):
    return loss_fn(
        target,
        sources,
        transforms,
        disparity_pyramid(depth),
        scene.K,
        translations.norm(dim=-1),
        translations,
        **kwargs,
    )


def test_disparity_pyramid_inverts_disparity_to_depth(plane_scene):
    _, depth = plane_scene(32, 96).render()
    disparity = disparity_pyramid(depth)[0]
    torch.testing.assert_close(disparity_to_depth(disparity, MIN_DEPTH), depth)


def test_true_geometry_beats_a_wrong_pose(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    loss_fn = SelfSupervisedLoss(min_depth=MIN_DEPTH)
    terms = run_loss(loss_fn, scene, target, sources, transforms, depth, translations)
    assert isinstance(terms, LossTerms)
    assert terms.velocity.item() == pytest.approx(0.0, abs=1e-9)

    wrong = [T.clone() for T in transforms]
    for T in wrong:
        T[:, 0, 3] += 0.3
    wrong_terms = run_loss(loss_fn, scene, target, sources, wrong, depth, translations)
    assert terms.photometric < 0.5 * wrong_terms.photometric
    assert terms.total < wrong_terms.total
    assert (
        terms.automask_fraction > 0.9
    )  # the true warp beats the unwarped sources almost everywhere


def test_velocity_sum_reduction_doubles_the_term(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=1)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 1)
    distances = translations.norm(dim=-1) + torch.tensor([[0.1, 0.2]], dtype=torch.float64)
    args = (target, sources, transforms, disparity_pyramid(depth), scene.K, distances, translations)
    mean = SelfSupervisedLoss(min_depth=MIN_DEPTH)(*args).velocity
    summed = SelfSupervisedLoss(min_depth=MIN_DEPTH, velocity_reduction="sum")(*args).velocity
    torch.testing.assert_close(summed, 2 * mean)
    with pytest.raises(ValueError, match="velocity_reduction"):
        SelfSupervisedLoss(velocity_reduction="median")


def test_terms_are_consistent(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=3)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 3)
    loss_fn = SelfSupervisedLoss(min_depth=MIN_DEPTH, smoothness_weight=1e-3, velocity_weight=0.05)
    distances = translations.norm(dim=-1) + torch.tensor([[0.1, 0.2]], dtype=torch.float64)
    terms = loss_fn(
        target, sources, transforms, disparity_pyramid(depth), scene.K, distances, translations
    )
    assert terms.total.shape == () and terms.total_per_sample.shape == (3,)
    torch.testing.assert_close(terms.total, terms.total_per_sample.mean())
    torch.testing.assert_close(
        terms.total, terms.photometric + 1e-3 * terms.smoothness + 0.05 * terms.velocity
    )
    # Per sample (0.1 + 0.2) / 2: the mean over the two sources, as the authors reduce it.
    torch.testing.assert_close(terms.velocity, torch.tensor(0.15, dtype=torch.float64))
    assert len(terms.warped) == 2
    assert all(w.shape == (3, 3, 32, 96) and not w.requires_grad for w in terms.warped)
    assert 0.0 <= terms.automask_fraction <= 1.0


def test_scales_are_combined_as_documented(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    disparities = [d * 1.3 for d in disparity_pyramid(depth)]  # imperfect, so terms are not ~0
    terms = SelfSupervisedLoss(min_depth=MIN_DEPTH, identity_noise_std=0.0)(
        target, sources, transforms, disparities, scene.K, translations.norm(dim=-1), translations
    )
    identity = identity_reprojection_errors(target, sources)
    photometric, smoothness = [], []
    for scale, disparity in enumerate(disparities):
        full = F.interpolate(disparity, size=(32, 96), mode="bilinear", align_corners=False)
        depth_s = disparity_to_depth(full, MIN_DEPTH)
        errors = torch.cat(
            [
                photometric_error(target, warp_image(s, depth_s, T, scene.K)[0])
                for s, T in zip(sources, transforms, strict=True)
            ],
            dim=1,
        )
        photometric.append(min_reprojection_loss(errors, identity, identity_noise_std=0.0)[0])
        smoothness.append(edge_aware_smoothness(disparity, target) / 2**scale)
    torch.testing.assert_close(terms.photometric, torch.stack(photometric).mean())
    torch.testing.assert_close(terms.smoothness, torch.stack(smoothness).mean())


@pytest.mark.parametrize("scales", [[0], [1, 3], [3, 0, 2]])
def test_a_subset_of_scales_averages_those_scales_only(plane_scene, rigid_transform, scales):
    """The loss on `scales` is the mean of the single-scale losses (whose mean over all scales
    is the default loss), and the other scales' disparities do not enter it."""
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    disparities = [d * 1.3 for d in disparity_pyramid(depth)]

    def terms(subset, disparities=disparities):
        loss = SelfSupervisedLoss(min_depth=MIN_DEPTH, identity_noise_std=0.0, scales=subset)
        return loss(
            target,
            sources,
            transforms,
            disparities,
            scene.K,
            translations.norm(dim=-1),
            translations,
        )

    single = {s: terms([s]) for s in range(4)}
    subset = terms(scales)
    for name in ("photometric", "smoothness"):
        expected = torch.stack([getattr(single[s], name) for s in scales]).mean()
        torch.testing.assert_close(getattr(subset, name), expected)
        everything = torch.stack([getattr(single[s], name) for s in range(4)]).mean()
        torch.testing.assert_close(getattr(terms(None), name), everything)
    others = [d if s in scales else d * 0.5 for s, d in enumerate(disparities)]
    torch.testing.assert_close(terms(scales, others).total, subset.total)
    assert not torch.allclose(terms(None, others).total, terms(None).total)


@pytest.mark.parametrize("scales", [[], [4], [-1], [1, 1]])
def test_impossible_scale_subsets_are_refused(scales):
    with pytest.raises(ValueError, match="scale"):
        SelfSupervisedLoss(num_scales=4, scales=scales)


def test_gradients_reach_disparities_and_poses(plane_scene, rigid_transform):
    scene = plane_scene(32, 96)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 1)
    disparities = [(1.1 * d).requires_grad_(True) for d in disparity_pyramid(depth)]
    axis_angle = torch.tensor([[0.01, 0.02, 0.0]], dtype=torch.float64, requires_grad=True)
    translation = torch.tensor([[0.0, 0.0, 0.45]], dtype=torch.float64, requires_grad=True)
    T_prev_target = pose_vector_to_transform(axis_angle, translation)
    terms = SelfSupervisedLoss(min_depth=MIN_DEPTH)(
        target,
        sources[:1],
        [T_prev_target],
        disparities,
        scene.K,
        torch.tensor([[0.5]], dtype=torch.float64),
        translation[:, None],
    )
    terms.total.backward()
    for scale, disparity in enumerate(disparities):
        assert disparity.grad is not None and disparity.grad.abs().sum() > 0, scale
    assert axis_angle.grad.abs().sum() > 0
    assert translation.grad.abs().sum() > 0


def test_zero_valid_mask_gives_zero_photometric(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    terms = run_loss(
        SelfSupervisedLoss(min_depth=MIN_DEPTH),
        scene,
        target,
        sources,
        transforms,
        depth,
        translations,
        valid_mask=torch.zeros(2, 1, 32, 96),
    )
    assert terms.photometric.item() == 0.0
    assert terms.smoothness > 0


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
def test_per_sample_losses_do_not_depend_on_batch_composition(size, plane_scene, rigid_transform):
    height, width = size
    scene = plane_scene(height, width, batch=3)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 3)
    # Make the samples differ: wrong depth scales and distances per sample.
    depth = depth * torch.tensor([1.0, 1.2, 0.9], dtype=torch.float64)[:, None, None, None]
    distances = translations.norm(dim=-1) * torch.tensor([[1.0], [1.1], [0.8]], dtype=torch.float64)
    # Without tie-breaking noise the auto-mask is deterministic whatever the batch.
    loss_fn = SelfSupervisedLoss(min_depth=MIN_DEPTH, identity_noise_std=0.0)
    disparities = disparity_pyramid(depth)
    batched = loss_fn(target, sources, transforms, disparities, scene.K, distances, translations)
    for i in range(3):
        one = slice(i, i + 1)
        alone = loss_fn(
            target[one],
            [s[one] for s in sources],
            [T[one] for T in transforms],
            [d[one] for d in disparities],
            scene.K[one],
            distances[one],
            translations[one],
        )
        torch.testing.assert_close(alone.total_per_sample, batched.total_per_sample[one])
    assert batched.total_per_sample.unique().numel() == 3


def test_precomputed_identity_errors_match(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    loss_fn = SelfSupervisedLoss(min_depth=MIN_DEPTH)
    identity = identity_reprojection_errors(target, sources)
    assert identity.shape == (2, 2, 32, 96)
    inside = run_loss(
        loss_fn,
        scene,
        target,
        sources,
        transforms,
        depth,
        translations,
        generator=torch.Generator().manual_seed(0),
    )
    reused = run_loss(
        loss_fn,
        scene,
        target,
        sources,
        transforms,
        depth,
        translations,
        identity_errors=identity,
        generator=torch.Generator().manual_seed(0),
    )
    torch.testing.assert_close(inside.total_per_sample, reused.total_per_sample)


def test_automask_can_be_disabled(plane_scene, rigid_transform):
    scene = plane_scene(32, 96, batch=2)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 2)
    # With the wrong depth some pixels are better explained by the unwarped sources.
    depth = depth * 3.0
    masked = run_loss(
        SelfSupervisedLoss(min_depth=MIN_DEPTH),
        scene,
        target,
        sources,
        transforms,
        depth,
        translations,
    )
    unmasked = run_loss(
        SelfSupervisedLoss(min_depth=MIN_DEPTH, automask=False),
        scene,
        target,
        sources,
        transforms,
        depth,
        translations,
    )
    assert masked.automask_fraction < 1.0
    assert unmasked.automask_fraction == 1.0
    assert unmasked.photometric > masked.photometric


def test_wrong_number_of_scales_raises(plane_scene, rigid_transform):
    scene = plane_scene(32, 96)
    target, depth, sources, transforms, translations = triplet(scene, rigid_transform, 1)
    with pytest.raises(ValueError):
        SelfSupervisedLoss(num_scales=3)(
            target,
            sources,
            transforms,
            disparity_pyramid(depth),
            scene.K,
            translations.norm(dim=-1),
            translations,
        )
