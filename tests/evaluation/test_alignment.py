"""Umeyama and trajectory alignment: known similarities are recovered exactly."""

import numpy as np
import pytest
from evo.core.geometry import umeyama_alignment
from hypothesis import given, settings
from hypothesis import strategies as st

from continual_slam.evaluation.alignment import align_trajectory, umeyama
from continual_slam.evaluation.trajectory_io import read_kitti_poses

POINTS = np.random.default_rng(0).normal(size=(50, 3)) * [5.0, 1.0, 20.0]


def _rotation(quaternion: np.ndarray) -> np.ndarray:
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


unit = st.floats(-1.0, 1.0)
quaternions = (
    st.tuples(unit, unit, unit, unit).map(np.array).filter(lambda q: np.linalg.norm(q) > 0.1)
)
translations = st.tuples(*[st.floats(-100.0, 100.0)] * 3).map(np.array)


@settings(max_examples=50, deadline=None, database=None)
@given(quaternions, translations, st.floats(0.05, 20.0))
def test_umeyama_recovers_a_known_similarity(quaternion, t, s):
    R = _rotation(quaternion)
    R_est, t_est, s_est = umeyama(POINTS, s * POINTS @ R.T + t, with_scale=True)
    assert np.allclose(R_est, R, atol=1e-9)
    assert np.allclose(t_est, t, atol=1e-7)
    assert s_est == pytest.approx(s, rel=1e-9)


@settings(max_examples=25, deadline=None, database=None)
@given(quaternions, translations)
def test_umeyama_without_scale_recovers_a_rigid_motion_and_reports_unit_scale(quaternion, t):
    R = _rotation(quaternion)
    R_est, t_est, s_est = umeyama(POINTS, POINTS @ R.T + t, with_scale=False)
    assert s_est == 1.0
    assert np.allclose(R_est, R, atol=1e-9) and np.allclose(t_est, t, atol=1e-7)


def test_umeyama_returns_a_rotation_even_when_a_reflection_fits_better():
    mirrored = POINTS * [1.0, 1.0, -1.0]
    R, _, _ = umeyama(POINTS, mirrored, with_scale=False)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(R.T @ R, np.eye(3))


def test_umeyama_rejects_collinear_points_and_mismatched_shapes():
    line = np.outer(np.arange(10.0), [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="collinear"):
        umeyama(line, line + 1.0, with_scale=True)
    with pytest.raises(ValueError, match=r"must both be \(N, 3\)"):
        umeyama(POINTS, POINTS[:-1], with_scale=False)


def test_umeyama_agrees_with_evo_on_real_trajectories(shared_data):
    gt = read_kitti_poses(shared_data / "kitti_metric/gt_poses/00.txt")[:, :3, 3]
    orb = read_kitti_poses(shared_data / "evo_reference/KITTI_00_ORB.txt")[:, :3, 3]
    for with_scale in (False, True):
        ours = umeyama(orb, gt, with_scale)
        theirs = umeyama_alignment(orb.T, gt.T, with_scale)
        for a, b in zip(ours, theirs, strict=True):
            assert np.allclose(a, b, rtol=1e-9, atol=1e-9)


def _inverse_similarity(T_world_cam, R, t, s):
    """Poses that the similarity (R, t, s) maps onto T_world_cam."""
    out = T_world_cam.copy()
    out[:, :3, :3] = R.T @ T_world_cam[:, :3, :3]
    out[:, :3, 3] = (T_world_cam[:, :3, 3] - t) @ R / s
    return out


def test_sim3_alignment_undoes_a_similarity_and_leaves_its_inputs_alone(curved_gt, T_known_sim3):
    pred = _inverse_similarity(curved_gt, *T_known_sim3)
    pred_before = pred.copy()
    assert np.allclose(align_trajectory(curved_gt, pred, "sim3"), curved_gt, atol=1e-8)
    assert np.array_equal(pred, pred_before)
    assert np.array_equal(align_trajectory(curved_gt, pred, "none"), pred)


def test_se3_alignment_undoes_a_rigid_motion_but_not_a_scale(curved_gt, T_known_sim3):
    R, t, _ = T_known_sim3
    assert np.allclose(
        align_trajectory(curved_gt, _inverse_similarity(curved_gt, R, t, 1.0), "se3"),
        curved_gt,
        atol=1e-8,
    )
    scaled = align_trajectory(curved_gt, _inverse_similarity(curved_gt, R, t, 2.0), "se3")
    assert not np.allclose(scaled[:, :3, 3], curved_gt[:, :3, 3], atol=1.0)


def test_scale_alignment_rescales_positions_about_the_origin_only(curved_gt, T_known_sim3):
    R, _, _ = T_known_sim3
    pred = curved_gt.copy()
    pred[:, :3, 3] *= 0.25
    pred[:, :3, :3] = R @ pred[:, :3, :3]
    aligned = align_trajectory(curved_gt, pred, "scale")
    assert np.allclose(aligned[:, :3, 3], curved_gt[:, :3, 3], atol=1e-9)
    assert np.array_equal(aligned[:, :3, :3], pred[:, :3, :3])


def test_unknown_alignment_and_shape_mismatch_are_errors(curved_gt):
    with pytest.raises(ValueError, match="unknown alignment 'affine'"):
        align_trajectory(curved_gt, curved_gt, "affine")
    with pytest.raises(ValueError, match="same N"):
        align_trajectory(curved_gt, curved_gt[:-1], "scale")
