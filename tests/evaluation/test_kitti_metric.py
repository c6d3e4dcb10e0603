"""The devkit metric against the reference values of ../shared/data/README.md."""

import numpy as np
import pytest

from continual_slam.evaluation.kitti_metric import kitti_errors, path_distances_m
from continual_slam.evaluation.trajectory_io import read_kitti_poses

REFERENCES = [
    (
        "kitti_metric/predictions/example_1/09.txt",
        "kitti_metric/gt_poses/09.txt",
        2.606843,
        0.287707,
    ),
    (
        "kitti_metric/predictions/example_1/10.txt",
        "kitti_metric/gt_poses/10.txt",
        2.293174,
        0.369335,
    ),
    ("evo_reference/KITTI_00_ORB.txt", "kitti_metric/gt_poses/00.txt", 0.6997, 0.2533),
    ("evo_reference/KITTI_00_SPTAM.txt", "kitti_metric/gt_poses/00.txt", 1.4870, 0.5577),
]


@pytest.mark.parametrize("prediction, ground_truth, t_err, r_err", REFERENCES)
def test_reproduces_the_reference_values(shared_data, prediction, ground_truth, t_err, r_err):
    errors = kitti_errors(
        read_kitti_poses(shared_data / ground_truth), read_kitti_poses(shared_data / prediction)
    )
    assert errors.t_err_percent == pytest.approx(t_err, abs=1e-3)
    assert errors.r_err_deg_per_100m == pytest.approx(r_err, abs=1e-3)


def _straight_line(n: int, step_m: float) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = np.arange(n) * step_m
    return poses


def test_perfect_prediction_has_zero_error_and_short_paths_have_no_segments():
    gt = _straight_line(200, 1.0)
    errors = kitti_errors(gt, gt.copy())
    assert errors.t_err_percent == 0.0 and errors.r_err_deg_per_100m == 0.0
    assert errors.segments > 0
    short = kitti_errors(gt[:100], gt[:100])  # 99 m of path: no 100 m segment
    assert short.t_err_percent is None and short.segments == 0


def test_scale_error_gives_its_percentage():
    gt = _straight_line(301, 1.0)
    errors = kitti_errors(gt, _straight_line(301, 1.05))
    assert errors.t_err_percent == pytest.approx(5.0, rel=1e-2)
    assert errors.r_err_deg_per_100m == pytest.approx(0.0, abs=1e-9)


def test_per_length_and_per_speed_bins_follow_the_devkit():
    # 1 m per frame at 10 Hz: a segment of L m ends at the first frame beyond L, L + 1 m and
    # L + 2 frames on, so a 5 % scale error is 5 (L + 1) / L % of L, and the speed is
    # L / (0.1 (L + 2)) in 9.80..9.98 m/s: within 2 m/s of the bin centres 8 and 10 only.
    gt = _straight_line(1001, 1.0)
    errors = kitti_errors(gt, _straight_line(1001, 1.05))
    assert sorted(errors.per_length) == [100.0 * k for k in range(1, 9)]
    for length, b in errors.per_length.items():
        assert b.t_err_percent == pytest.approx(5.0 * (length + 1) / length, rel=1e-9)
    assert sorted(errors.per_speed) == [8.0, 10.0]
    for b in errors.per_speed.values():
        assert b.segments == errors.segments
        assert b.t_err_percent == pytest.approx(errors.t_err_percent, rel=1e-12)
    assert sum(b.segments for b in errors.per_length.values()) == errors.segments
    # Timestamps at 20 Hz double every speed: bins 18 and 20.
    at_20_hz = kitti_errors(gt, gt, times_s=0.05 * np.arange(1001))
    assert sorted(at_20_hz.per_speed) == [18.0, 20.0]
    as_dict = errors.to_dict()
    assert set(as_dict["per_speed"]) == {"8", "10"}
    assert as_dict["per_length"]["100"]["segments"] == errors.per_length[100.0].segments


def test_a_bin_needs_three_segments_as_in_the_devkit():
    # 100 m segments start every 10 frames and end 101 frames later.
    two = kitti_errors(_straight_line(121, 1.0), _straight_line(121, 1.02))
    assert two.segments == 2 and two.t_err_percent == pytest.approx(2.02, rel=1e-9)
    assert two.per_length == {} and two.per_speed == {}
    three = kitti_errors(_straight_line(122, 1.0), _straight_line(122, 1.02))
    assert three.segments == 3 and three.per_length[100.0].segments == 3


def _inverse_similarity(T_world_cam, R, t, s):
    out = T_world_cam.copy()
    out[:, :3, :3] = R.T @ T_world_cam[:, :3, :3]
    out[:, :3, 3] = (T_world_cam[:, :3, 3] - t) @ R / s
    return out


def test_alignment_options_remove_what_they_model(curved_gt, T_known_sim3):
    R, t, s = T_known_sim3
    pred = _inverse_similarity(curved_gt, R, t, s)
    unaligned = kitti_errors(curved_gt, pred)
    # A rigid motion cancels in relative poses; the scale 1/s stays: t_err = |1 - 1/s| chord / L.
    assert unaligned.t_err_percent == pytest.approx(100.0 * (1.0 / s - 1.0), rel=3e-3)
    assert unaligned.r_err_deg_per_100m == pytest.approx(0.0, abs=1e-6)
    se3 = kitti_errors(curved_gt, pred, align="se3")
    assert se3.t_err_percent == pytest.approx(unaligned.t_err_percent, rel=1e-9)
    sim3 = kitti_errors(curved_gt, pred, align="sim3")
    assert sim3.t_err_percent == pytest.approx(0.0, abs=1e-6)
    scaled = curved_gt.copy()
    scaled[:, :3, 3] *= 3.0
    assert kitti_errors(curved_gt, scaled).t_err_percent == pytest.approx(200.0, rel=3e-3)
    assert kitti_errors(curved_gt, scaled, align="scale").t_err_percent == pytest.approx(
        0.0, abs=1e-6
    )


def test_path_distances_sum_steps():
    assert np.allclose(path_distances_m(_straight_line(4, 2.0)), [0, 2, 4, 6])
