"""ATE / RPE through evo against evo's stored results, and the per-scene metrics of a run."""

import io
import json
import zipfile

import numpy as np
import pytest

from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.evaluation.trajectory_metrics import (
    STATISTICS,
    ape_errors,
    ape_statistics,
    rpe_errors,
    rpe_statistics,
    scene_trajectory_metrics,
)

ESTIMATES = {"orb": "KITTI_00_ORB.txt", "sptam": "KITTI_00_SPTAM.txt"}


def _stored(shared_data, name):
    """stats.json and error_array.npz of one of evo's result zips, read in place."""
    with zipfile.ZipFile(shared_data / "evo_reference/res_files" / f"{name}.zip") as archive:
        stats = json.loads(archive.read("stats.json"))
        errors = np.load(io.BytesIO(archive.read("error_array.npz")))
    return stats, errors


def _kitti_00(shared_data, estimate):
    gt = read_kitti_poses(shared_data / "kitti_metric/gt_poses/00.txt")
    return gt, read_kitti_poses(shared_data / "evo_reference" / ESTIMATES[estimate])


def test_reproduces_the_readme_ape_of_orb_slam(shared_data):
    statistics = ape_statistics(*_kitti_00(shared_data, "orb"), align="se3")
    assert statistics["rmse"] == pytest.approx(1.3034497, abs=1e-5)
    assert statistics["mean"] == pytest.approx(1.1569971, abs=1e-5)
    assert statistics["max"] == pytest.approx(3.5879491, abs=1e-5)


@pytest.mark.parametrize("estimate", sorted(ESTIMATES))
def test_reproduces_evos_stored_ape_with_se3_alignment(shared_data, estimate):
    stats, stored_errors = _stored(shared_data, f"{estimate}_ape")
    gt, pred = _kitti_00(shared_data, estimate)
    pred_before = pred.copy()
    statistics = ape_statistics(gt, pred, align="se3")
    for name in STATISTICS:
        assert statistics[name] == pytest.approx(stats[name], abs=1e-5), name
    assert statistics["count"] == len(gt)
    assert np.allclose(ape_errors(gt, pred, align="se3"), stored_errors, atol=1e-5)
    assert np.array_equal(pred, pred_before), "alignment must not touch the caller's poses"


@pytest.mark.parametrize("estimate", sorted(ESTIMATES))
def test_reproduces_evos_stored_rpe_of_10_m_pairs(shared_data, estimate):
    # The stored zips come from an older evo whose consecutive-pair filter started at the first
    # pose 10 m along; the installed evo (1.38) also pairs pose 0 with it. The rest are the same.
    stats, stored_errors = _stored(shared_data, f"{estimate}_rpe")
    errors = rpe_errors(*_kitti_00(shared_data, estimate), delta=10, delta_unit="meters")
    assert len(errors) == len(stored_errors) + 1
    assert np.allclose(errors[1:], stored_errors, atol=1e-5)
    assert np.sqrt(np.mean(errors[1:] ** 2)) == pytest.approx(stats["rmse"], abs=1e-5)
    assert errors[1:].max() == pytest.approx(stats["max"], abs=1e-5)


def test_rpe_of_a_constant_offset_is_zero_and_its_ate_is_the_offset(curved_gt):
    pred = curved_gt.copy()
    pred[:, :3, 3] += [0.3, 0.0, -0.4]
    ate = ape_statistics(curved_gt, pred)
    assert ate["rmse"] == pytest.approx(0.5) and ate["min"] == pytest.approx(0.5)
    assert ape_statistics(curved_gt, pred, align="se3")["rmse"] == pytest.approx(0.0, abs=1e-9)
    for unit, delta in (("frames", 1), ("frames", 7), ("meters", 25.0)):
        rpe = rpe_statistics(curved_gt, pred, delta=delta, delta_unit=unit)
        assert rpe["max"] == pytest.approx(0.0, abs=1e-9)
    assert rpe_statistics(curved_gt, pred, delta=7)["count"] == len(range(0, 400 - 7, 7))


def test_rpe_measures_a_per_frame_drift(curved_gt):
    # Each step of the prediction is 2 % longer: a 1 m step is 2 cm off, 5 m are 10 cm.
    steps = np.linalg.inv(curved_gt[:-1]) @ curved_gt[1:]
    steps[:, :3, 3] *= 1.02
    pred = [curved_gt[0]]
    for step in steps:
        pred.append(pred[-1] @ step)
    pred = np.stack(pred)
    assert rpe_statistics(curved_gt, pred)["mean"] == pytest.approx(0.02, rel=1e-4)
    assert rpe_statistics(curved_gt, pred, delta=5)["mean"] == pytest.approx(0.1, rel=1e-3)
    rotation = rpe_statistics(curved_gt, pred, relation="rotation")
    assert rotation["max"] == pytest.approx(0.0, abs=1e-6)


def test_rpe_rejects_bad_deltas(curved_gt):
    with pytest.raises(ValueError, match="whole number of frames"):
        rpe_statistics(curved_gt, curved_gt, delta=1.5)
    with pytest.raises(ValueError, match="positive"):
        rpe_statistics(curved_gt, curved_gt, delta=0)
    with pytest.raises(ValueError, match="empty index list"):
        rpe_statistics(curved_gt, curved_gt, delta=5000.0, delta_unit="meters")
    with pytest.raises(ValueError, match="unknown delta unit"):
        rpe_statistics(curved_gt, curved_gt, delta_unit="seconds")


def test_scene_metrics_are_unaligned_and_start_at_the_first_ground_truth_pose(curved_gt):
    # The run's prediction starts at the identity; the ground truth anywhere in its world.
    T_world_start = np.eye(4)
    T_world_start[:3, 3] = [100.0, 2.0, -50.0]
    gt = T_world_start @ curved_gt
    pred = curved_gt.copy()
    pred[:, :3, 3] += [0.0, 0.0, 0.5]
    metrics = scene_trajectory_metrics(gt, pred)
    assert metrics["ate_m"] == pytest.approx(0.5)
    assert metrics["rpe_trans_m"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["t_err_percent"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["kitti_segments"] > 0
    assert metrics["path_length_m"] == pytest.approx(399.0, rel=1e-3)
    assert metrics["estimate_path_length_m"] == pytest.approx(399.0, rel=1e-3)
    assert metrics["path_length_ratio"] == pytest.approx(1.0)
    assert metrics["ate_percent_of_path"] == pytest.approx(100.0 * 0.5 / 399.0, rel=1e-3)
    half_scale = curved_gt.copy()
    half_scale[:, :3, 3] *= 0.5
    assert scene_trajectory_metrics(gt, half_scale)["path_length_ratio"] == pytest.approx(0.5)
    # The arc turns by 399 / 1500 rad, wherever the ground truth's world frame is.
    assert metrics["heading_change_deg"] == pytest.approx(np.degrees(399 / 1500), rel=1e-6)
    single = scene_trajectory_metrics(gt[:1], pred[:1])
    assert np.isnan(single["rpe_trans_m"]) and single["t_err_percent"] is None
