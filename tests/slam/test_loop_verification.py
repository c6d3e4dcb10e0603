"""Photometric verification of loop candidates (relative and absolute thresholds), the
odometry-error reference, and the loop transform's direction."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tests.slam.support import pose, pose_output

from continual_slam.slam.gtsam_backend import loop_transform
from continual_slam.slam.loop_verification import (
    ACCEPTED,
    IMPLAUSIBLE_TRANSLATION,
    LOW_OVERLAP,
    NO_REFERENCE,
    NON_FINITE_POSE,
    PHOTOMETRIC_INCONSISTENT,
    PhotometricVerifier,
    warp_error,
)
from continual_slam.slam.reference_error import OdometryErrorReference

REVISIT = (3, 72)  # frame 72 of the second lap passes where frame 3 was


def check(
    loop_scene, earlier: int, later: int, T_earlier_later, verifier=None, depth=None, reference=None
):
    """The default (relative) verifier against the later frame's true odometry step unless told
    otherwise."""
    verifier = verifier or PhotometricVerifier()
    frames = loop_scene.frames
    return verifier(
        frames[later].image,
        frames[earlier].image,
        loop_scene.depth_m[later] if depth is None else depth,
        frames[later].K,
        T_earlier_later,
        reference_error=step_error(loop_scene, later) if reference is None else reference,
    )


def true_transform(loop_scene, earlier: int, later: int) -> np.ndarray:
    T = loop_scene.T_world_cam
    return np.linalg.inv(T[earlier]) @ T[later]


def step_error(loop_scene, later: int) -> float:
    """The odometry step's warp error into frame `later` with true depth and motion."""
    frames = loop_scene.frames
    error, _ = warp_error(
        frames[later].image,
        frames[later - 1].image,
        loop_scene.depth_m[later],
        frames[later].K,
        true_transform(loop_scene, later - 1, later),
    )
    return error


def test_true_revisit_with_the_true_transform_is_accepted(loop_scene):
    earlier, later = REVISIT
    assert loop_scene.near(earlier, later, 1.0)
    result = check(loop_scene, earlier, later, true_transform(loop_scene, earlier, later))
    assert result.reason == ACCEPTED and result.accepted
    assert result.photometric_error < 0.1 and result.overlap > 0.9
    assert result.reference_error == step_error(loop_scene, later)
    assert result.max_error == pytest.approx(1.05 * result.reference_error)


def test_true_revisit_with_a_wrong_transform_is_rejected(loop_scene):
    earlier, later = REVISIT
    wrong = true_transform(loop_scene, earlier, later) @ pose(translation=(1.0, 0.0, 0.0))
    result = check(loop_scene, earlier, later, wrong)
    assert result.reason == PHOTOMETRIC_INCONSISTENT and not result.accepted
    assert result.photometric_error > result.max_error
    absolute = check(loop_scene, earlier, later, wrong, PhotometricVerifier("absolute"))
    assert absolute.reason == PHOTOMETRIC_INCONSISTENT and absolute.photometric_error > 0.15


def test_the_relative_threshold_follows_the_reference(loop_scene):
    """One pair, one error: accepted or not only by where the reference puts the threshold."""
    earlier, later = REVISIT
    T = true_transform(loop_scene, earlier, later) @ pose(translation=(0.3, 0.0, 0.0))
    verifier = PhotometricVerifier(max_error_ratio=2.0)
    error = check(loop_scene, earlier, later, T, verifier).photometric_error
    above = check(loop_scene, earlier, later, T, verifier, reference=1.01 * error / 2.0)
    below = check(loop_scene, earlier, later, T, verifier, reference=0.99 * error / 2.0)
    assert above.accepted and above.max_error == pytest.approx(1.01 * error)
    assert below.reason == PHOTOMETRIC_INCONSISTENT
    assert above.photometric_error == below.photometric_error == error


def test_absolute_threshold_ignores_the_reference(loop_scene):
    earlier, later = REVISIT
    T = true_transform(loop_scene, earlier, later)
    verifier = PhotometricVerifier("absolute", max_photometric_error=0.15)
    for reference in (1e-6, 10.0):
        result = check(loop_scene, earlier, later, T, verifier, reference=reference)
        assert result.accepted and result.max_error == 0.15


def test_relative_threshold_without_a_reference_rejects(loop_scene):
    earlier, later = REVISIT
    frames = loop_scene.frames
    result = PhotometricVerifier()(
        frames[later].image,
        frames[earlier].image,
        loop_scene.depth_m[later],
        frames[later].K,
        true_transform(loop_scene, earlier, later),
    )
    assert result.reason == NO_REFERENCE and result.photometric_error is not None


def test_reference_is_the_running_median_of_the_window():
    reference = OdometryErrorReference(window=3)
    assert reference.value() is None
    for error in (0.9, 0.1, float("nan"), 0.2, 0.3):
        reference.add(error)
    assert len(reference) == 3 and reference.value() == pytest.approx(0.2)  # of 0.1, 0.2, 0.3
    restored = OdometryErrorReference(window=3)
    restored.load_state_dict(reference.state_dict())
    assert restored.value() == reference.value()
    restored.add(1.0)
    assert restored.value() == pytest.approx(0.3)
    with pytest.raises(ValueError, match="window"):
        OdometryErrorReference(window=4).load_state_dict(reference.state_dict())
    with pytest.raises(ValueError, match="at least 1"):
        OdometryErrorReference(window=0)


def test_the_inverted_loop_transform_is_rejected(loop_scene):
    """The authors' inverted edge: on a revisit 0.5 m and a few degrees off, its warp fails."""
    earlier, later = REVISIT
    inverted = np.linalg.inv(true_transform(loop_scene, earlier, later))
    assert not check(loop_scene, earlier, later, inverted).accepted


def test_different_places_are_rejected(loop_scene):
    earlier, later = 40, 72  # the opposite side of the block
    assert not loop_scene.near(earlier, later, 10.0)
    identity = check(loop_scene, earlier, later, np.eye(4))
    assert identity.reason == PHOTOMETRIC_INCONSISTENT
    truth = check(loop_scene, earlier, later, true_transform(loop_scene, earlier, later))
    assert truth.reason in (LOW_OVERLAP, IMPLAUSIBLE_TRANSLATION)
    lenient = PhotometricVerifier(max_translation_m=100.0)
    truth = check(loop_scene, earlier, later, true_transform(loop_scene, earlier, later), lenient)
    assert truth.reason == LOW_OVERLAP and truth.photometric_error is None


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_loop_pose_is_rejected(loop_scene, bad):
    earlier, later = REVISIT
    T = true_transform(loop_scene, earlier, later)
    T[1, 3] = bad
    result = check(loop_scene, earlier, later, T)
    assert result.reason == NON_FINITE_POSE and result.photometric_error is None


def test_long_loop_translation_is_not_believed(loop_scene):
    earlier, later = REVISIT
    far = pose(translation=(0.0, 0.0, 25.0))
    assert check(loop_scene, earlier, later, far).reason == IMPLAUSIBLE_TRANSLATION


def test_pixels_without_finite_depth_are_left_out(loop_scene):
    earlier, later = REVISIT
    depth = loop_scene.depth_m[later].clone()
    depth[:, : depth.shape[1] // 2] = float("nan")  # the upper half
    result = check(
        loop_scene, earlier, later, true_transform(loop_scene, earlier, later), None, depth
    )
    assert result.accepted and np.isfinite(result.photometric_error)
    result = check(
        loop_scene, earlier, later, np.eye(4), None, torch.full_like(depth, float("nan"))
    )
    assert result.reason == LOW_OVERLAP


def test_settings_are_checked():
    with pytest.raises(ValueError):
        PhotometricVerifier(min_overlap=1.5)
    with pytest.raises(ValueError):
        PhotometricVerifier(max_photometric_error=0.0)
    with pytest.raises(ValueError):
        PhotometricVerifier(max_error_ratio=-1.0)
    with pytest.raises(ValueError, match="relative"):
        PhotometricVerifier(threshold="fixed")


class FixedPoseNet(torch.nn.Module):
    def __init__(self, T_later_earlier: np.ndarray) -> None:
        super().__init__()
        self.T_later_earlier = T_later_earlier
        self.seen = None

    def forward(self, earlier, later):
        self.seen = (earlier, later)
        return pose_output(self.T_later_earlier)


def test_loop_transform_inverts_the_posenet_output():
    """PoseNet(earlier, later) gives T_later_earlier; the edge needs T_earlier_later."""
    T_later_earlier = pose((0.1, -0.3, 0.05), (1.0, 0.2, -4.0))
    net = FixedPoseNet(T_later_earlier)
    earlier, later = torch.zeros(1, 3, 8, 8), torch.ones(1, 3, 8, 8)
    T_earlier_later = loop_transform(net, earlier, later)
    assert net.seen[0] is earlier and net.seen[1] is later  # temporal order
    np.testing.assert_allclose(T_earlier_later, np.linalg.inv(T_later_earlier), atol=1e-6)
    assert T_earlier_later.dtype == np.float64
