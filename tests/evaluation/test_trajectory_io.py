"""KITTI pose and timestamp files: round trips, and malformed text always names FILE:LINE."""

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from continual_slam.evaluation.trajectory_io import (
    format_kitti_poses,
    read_kitti_pose_pair,
    read_kitti_poses,
    read_times,
)

FUZZ = settings(
    max_examples=150,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


def _straight_line(n: int, step_m: float) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 2, 3] = np.arange(n) * step_m
    return poses


def _write(path, text: str):
    path.write_bytes(text.encode("utf-8"))
    return path


def test_pose_files_round_trip_and_malformed_lines_name_file_and_line(tmp_path):
    poses = _straight_line(3, 0.5)
    path = _write(tmp_path / "poses.txt", format_kitti_poses(poses))
    assert np.allclose(read_kitti_poses(path), poses)
    bad = _write(tmp_path / "bad.txt", format_kitti_poses(poses) + "1 2 3\n")
    with pytest.raises(ValueError, match=rf"{bad}:4: expected 12 numbers, got 3"):
        read_kitti_poses(bad)
    _write(bad, "1 0 0 0 0 1 0 0 0 0 1 nan\n")
    with pytest.raises(ValueError, match=rf"{bad}:1: non-finite"):
        read_kitti_poses(bad)
    _write(bad, "1 0 0 0 0 1 0 0 0 0 1 1_0\n")
    with pytest.raises(ValueError, match=rf"{bad}:1: not a number: '1_0'"):
        read_kitti_poses(bad)
    _write(bad, "\n\n2 0 0 0 0 1 0 0 0 0 1 0\n")
    with pytest.raises(ValueError, match=rf"{bad}:3: the 3x3 part is not a rotation"):
        read_kitti_poses(bad)
    _write(bad, "-1 0 0 0 0 -1 0 0 0 0 -1 0\n")  # orthogonal, but a reflection
    with pytest.raises(ValueError, match=rf"{bad}:1: the 3x3 part is not a rotation"):
        read_kitti_poses(bad)
    _write(bad, "1e200 1e200 0 0 1e200 -1e200 0 0 0 0 1 0\n")  # R^T R overflows
    with pytest.raises(ValueError, match=rf"{bad}:1: the 3x3 part is not a rotation"):
        read_kitti_poses(bad)
    _write(bad, " \n\t\n")
    with pytest.raises(ValueError, match="holds no poses"):
        read_kitti_poses(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_kitti_poses(tmp_path / "missing.txt")


def test_lines_are_counted_at_newlines_only(tmp_path):
    # A form feed is a line break for str.splitlines, not for an editor.
    line = format_kitti_poses(_straight_line(1, 1.0))
    path = _write(tmp_path / "poses.txt", line + "\x0c\n1 2\n")
    with pytest.raises(ValueError, match=rf"{path}:3: expected 12 numbers, got 2"):
        read_kitti_poses(path)
    path.write_bytes(line.encode() + b"\xff\xfe\n")
    with pytest.raises(ValueError, match=rf"{path}:2: not UTF-8 text"):
        read_kitti_poses(path)


def test_pose_pairs_of_different_lengths_name_the_first_unmatched_line(tmp_path):
    gt = _write(tmp_path / "gt.txt", format_kitti_poses(_straight_line(5, 1.0)))
    pred = _write(tmp_path / "pred.txt", "\n" + format_kitti_poses(_straight_line(3, 1.0)))
    with pytest.raises(ValueError, match=rf"{gt}:4: pose 4 has no counterpart in {pred}"):
        read_kitti_pose_pair(gt, pred)
    with pytest.raises(ValueError, match=rf"{gt}:4: pose 4 has no counterpart in {pred}"):
        read_kitti_pose_pair(pred, gt)
    same, other = read_kitti_pose_pair(gt, gt)
    assert same.shape == other.shape == (5, 4, 4)


def test_times_are_read_and_checked(tmp_path):
    times = _write(tmp_path / "times.txt", "0.0\n1.036e-01\n0.2\n")
    assert np.allclose(read_times(times, count=3), [0.0, 0.1036, 0.2])
    with pytest.raises(ValueError, match=rf"{times}:3: timestamp 3 has no pose"):
        read_times(times, count=2)
    with pytest.raises(ValueError, match=rf"{times}:3: the last of 3 timestamps.* 4 poses"):
        read_times(times, count=4)
    _write(times, "0.0\n0.2\n0.2\n")
    with pytest.raises(ValueError, match=rf"{times}:3: timestamp 0.2 is not after"):
        read_times(times)
    _write(times, "0.0 1.0\n")
    with pytest.raises(ValueError, match=rf"{times}:1: expected 1 numbers, got 2"):
        read_times(times)


def test_reads_the_real_ground_truth(shared_data):
    poses = read_kitti_poses(shared_data / "kitti_odometry/poses/06.txt")
    assert poses.shape == (51, 4, 4)
    times = read_times(shared_data / "kitti_odometry/sequences/06/times.txt", count=len(poses))
    assert times[0] == 0.0 and np.all(np.diff(times) > 0.09)


# Generated files: every line is valid, blank, or broken in a way that must be reported.
unit = st.floats(-1.0, 1.0)
rotations = st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1)
finite = st.floats(-1e6, 1e6, allow_nan=False)
valid_pose = st.tuples(rotations, st.tuples(finite, finite, finite))
blank = st.sampled_from(["", " ", "\t", "  \r", "\u00a0"])
# Tokens that are not numbers: any text without a digit, plus tricky ones that hold digits.
not_a_number = st.text(
    alphabet=st.characters(blacklist_categories=["Nd", "Zs", "Cc", "Zl", "Zp", "Cs"]), min_size=1
) | st.sampled_from(["1,5", "0x1f", "1_0", "--1", "1e", "1.2.3", "\u0661", "1e+", "+-2", "½"])
non_finite = st.sampled_from(["nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-4e400"])


def _pose(quaternion, t) -> np.ndarray:
    w, x, y, z = np.asarray(quaternion) / np.linalg.norm(quaternion)
    pose = np.eye(4)
    pose[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    pose[:3, 3] = t
    return pose


@st.composite
def line_specs(draw):
    kind = draw(st.sampled_from(["pose", "pose", "pose", "blank", "count", "word", "non-finite"]))
    if kind == "blank":
        return kind, draw(blank), None
    pose = _pose(*draw(valid_pose))
    words = [repr(float(v)) for v in pose[:3, :4].ravel()]
    if kind == "count":
        keep = draw(st.integers(1, 24).filter(lambda k: k != 12))
        words = (words * 2)[:keep]
    elif kind in ("word", "non-finite"):
        token = draw(not_a_number if kind == "word" else non_finite)
        words[draw(st.integers(0, 11))] = token
    separator = draw(st.sampled_from([" ", "  ", "\t", " \t "]))
    return kind, separator.join(words) + draw(st.sampled_from(["", " ", "\r"])), pose


@FUZZ
@given(st.lists(line_specs(), max_size=8))
def test_generated_files_give_their_poses_or_the_first_bad_line(tmp_path, specs):
    path = _write(tmp_path / "generated.txt", "\n".join(text for _, text, _ in specs))
    bad = [number for number, (kind, _, _) in enumerate(specs, 1) if kind not in ("pose", "blank")]
    poses = [pose for kind, _, pose in specs if kind == "pose"]
    if bad:
        with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:{bad[0]}: "):
            read_kitti_poses(path)
    elif not poses:
        with pytest.raises(ValueError, match="holds no poses"):
            read_kitti_poses(path)
    else:
        assert np.array_equal(read_kitti_poses(path), np.stack(poses))


@FUZZ
@given(
    st.text(
        alphabet=st.sampled_from("0123456789.-+eE \t\n\r,xn")
        | st.characters(blacklist_categories=["Cs"])
    )
)
def test_arbitrary_text_is_read_or_rejected_with_file_and_line(tmp_path, text):
    path = _write(tmp_path / "arbitrary.txt", text)
    try:
        poses = read_kitti_poses(path)
    except ValueError as error:
        message = str(error)
        located = re.match(rf"^{re.escape(str(path))}:(\d+): ", message)
        assert located or message == f"pose file {path} holds no poses", message
        if located:  # the line named is a line of the file that holds data (blank ones skip)
            lines = text.split("\n")
            line_number = int(located.group(1))
            assert 1 <= line_number <= len(lines) and lines[line_number - 1].split(), message
        return
    assert poses.ndim == 3 and poses.shape[1:] == (4, 4) and np.isfinite(poses).all()
    assert len(poses) == sum(1 for line in text.split("\n") if line.split())


@FUZZ
@given(st.binary(max_size=200))
def test_arbitrary_bytes_are_read_or_rejected_with_file_and_line(tmp_path, data):
    path = tmp_path / "bytes.txt"
    path.write_bytes(data)
    try:
        read_kitti_poses(path)
    except ValueError as error:
        message = str(error)
        assert message.startswith(f"{path}:") or message.endswith("holds no poses"), message
