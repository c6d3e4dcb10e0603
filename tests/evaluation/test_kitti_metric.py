"""The devkit metric against the reference values of ../shared/data/README.md."""

import numpy as np
import pytest

from continual_slam.evaluation.kitti_metric import kitti_errors, path_distances_m
from continual_slam.evaluation.trajectory_io import format_kitti_poses, read_kitti_poses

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


def test_path_distances_sum_steps():
    assert np.allclose(path_distances_m(_straight_line(4, 2.0)), [0, 2, 4, 6])


def test_pose_files_round_trip_and_malformed_lines_name_file_and_line(tmp_path):
    poses = _straight_line(3, 0.5)
    path = tmp_path / "poses.txt"
    path.write_text(format_kitti_poses(poses))
    assert np.allclose(read_kitti_poses(path), poses)
    bad = tmp_path / "bad.txt"
    bad.write_text(format_kitti_poses(poses) + "1 2 3\n")
    with pytest.raises(ValueError, match=rf"{bad}:4: expected 12 numbers"):
        read_kitti_poses(bad)
    bad.write_text("1 0 0 0 0 1 0 0 0 0 1 nan\n")
    with pytest.raises(ValueError, match=rf"{bad}:1: non-finite"):
        read_kitti_poses(bad)
