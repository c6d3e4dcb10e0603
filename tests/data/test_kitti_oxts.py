from pathlib import Path

import numpy as np
import pytest
from tests.testing.kitti import write_sequence

from continual_slam.data.files import DatasetFormatError
from continual_slam.data.kitti_odometry import KittiOdometrySequence
from continual_slam.data.kitti_raw import ODOMETRY_RAW_DRIVES, oxts_speeds_mps, raw_drive

# (vf, vl, vu) in m/s per raw frame and the norms the loader must report
VELOCITIES = [(3.0, 4.0, 0.0), (1.0, 2.0, 2.0), (0.0, 0.0, 0.0), (2.0, -3.0, 6.0)]
SPEEDS_MPS = [5.0, 3.0, 0.0, 7.0]


def oxts_line(velocity=(0.0, 0.0, 0.0), columns: int = 30) -> str:
    """One OXTS line: lat, lon, alt, roll, pitch, yaw, vn, ve, vf, vl, vu, ... (30 numbers)."""
    values = [49.0, 8.4, 115.0, 0.01, -0.02, 1.5, 9.0, -9.0, *velocity]
    values += [0.1 * k for k in range(30 - len(values))]
    return " ".join(f"{v:.12g}" for v in values[:columns]) + "\n"


def write_oxts(raw_root: Path, date: str, drive: int, lines: dict[int, str]) -> Path:
    """OXTS files of one KITTI raw sync drive, {raw frame: file text}."""
    drive_dir = raw_root / date / f"{date}_drive_{drive:04d}_sync"
    (drive_dir / "oxts" / "data").mkdir(parents=True)
    (drive_dir / "oxts" / "timestamps.txt").write_text(
        "".join(f"2011-09-30 12:00:{i:02d}.000000000\n" for i in range(len(lines)))
    )
    for frame, text in lines.items():
        (drive_dir / "oxts" / "data" / f"{frame:010d}.txt").write_text(text)
    return drive_dir


def test_speeds_are_the_norm_of_the_oxts_velocities(tmp_path):
    write_sequence(tmp_path / "odometry", sequence_name="06")
    lines = {i: oxts_line(v) for i, v in enumerate(VELOCITIES)}
    write_oxts(tmp_path / "raw", "2011_09_30", 20, lines)
    sequence = KittiOdometrySequence(
        tmp_path / "odometry", "06", speed_source="oxts", raw_root=tmp_path / "raw"
    )
    np.testing.assert_allclose(sequence.speeds_mps, SPEEDS_MPS, rtol=1e-12)
    assert sequence[3].speed_mps == pytest.approx(7.0)
    assert sequence.speed_source_description == "oxts (2011_09_30_drive_0020_sync)"


def test_sequence_08_starts_at_raw_frame_1100_and_frame_ranges_follow(tmp_path):
    write_sequence(tmp_path / "odometry", sequence_name="08")
    lines = {i: oxts_line((50.0, 0.0, 0.0)) for i in range(4)}  # frames 0-3 must not be read
    lines |= {1100 + i: oxts_line(v) for i, v in enumerate(VELOCITIES)}
    write_oxts(tmp_path / "raw", "2011_09_30", 28, lines)
    options = {"speed_source": "oxts", "raw_root": tmp_path / "raw"}
    sequence = KittiOdometrySequence(tmp_path / "odometry", 8, **options)
    np.testing.assert_allclose(sequence.speeds_mps, SPEEDS_MPS, rtol=1e-12)
    part = KittiOdometrySequence(tmp_path / "odometry", 8, first_frame=1, stride=2, **options)
    np.testing.assert_allclose(part.speeds_mps, [SPEEDS_MPS[1], SPEEDS_MPS[3]], rtol=1e-12)


def test_the_table_covers_sequences_00_to_10_but_03():
    assert sorted(ODOMETRY_RAW_DRIVES) == [f"{i:02d}" for i in range(11) if i != 3]
    assert raw_drive("00").folder_name == "2011_10_03_drive_0027_sync"
    assert raw_drive("08").first_frame == 1100 and raw_drive("08").last_frame == 5170


def test_drive_lengths_match_the_official_ground_truth(shared_data):
    gt_dir = shared_data / "kitti_metric" / "gt_poses"
    if not gt_dir.is_dir():
        pytest.skip(f"KITTI ground-truth poses not found at {gt_dir}")
    for sequence, drive in ODOMETRY_RAW_DRIVES.items():
        rows = len((gt_dir / f"{sequence}.txt").read_text().splitlines())
        assert rows == drive.num_frames, sequence


def test_sequences_without_raw_oxts_data(tmp_path):
    with pytest.raises(DatasetFormatError, match="03 has no OXTS data.*speed_source=poses"):
        raw_drive("03")
    with pytest.raises(DatasetFormatError, match="'11' has no known KITTI raw drive"):
        raw_drive("11")
    write_sequence(tmp_path, sequence_name="06")
    with pytest.raises(ValueError, match="needs raw_root.*2011_09_30/"):
        KittiOdometrySequence(tmp_path, "06", speed_source="oxts")


def test_missing_drive_and_oxts_files(tmp_path):
    write_sequence(tmp_path / "odometry", sequence_name="06")
    options = {"speed_source": "oxts", "raw_root": tmp_path / "raw"}
    with pytest.raises(DatasetFormatError, match=r"drive folder .*2011_09_30_drive_0020_sync"):
        KittiOdometrySequence(tmp_path / "odometry", "06", **options)
    write_oxts(tmp_path / "raw", "2011_09_30", 20, {0: oxts_line(), 1: oxts_line()})
    with pytest.raises(DatasetFormatError, match=r"2 of the 4 OXTS .* first .*0000000002.txt"):
        KittiOdometrySequence(tmp_path / "odometry", "06", **options)


def test_more_images_than_the_drive_has_frames_is_refused(tmp_path):
    write_oxts(tmp_path, "2011_09_30", 16, {0: oxts_line()})
    with pytest.raises(DatasetFormatError, match="272 images but its raw drive .* 271 frames"):
        oxts_speeds_mps(tmp_path, "04", np.arange(1), sequence_length=272)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (oxts_line(columns=29), r"0000000002.txt, line 1: expected 30 number\(s\), got 29"),
        (oxts_line((1.0, float("nan"), 0.0)), r"0000000002.txt, line 1: non-finite value"),
        (oxts_line().replace("115", "x", 1), r"0000000002.txt, line 1: not a number"),
        ("", r"0000000002.txt holds 0 OXTS lines, expected one"),
        (oxts_line() * 2, r"0000000002.txt holds 2 OXTS lines, expected one"),
    ],
)
def test_malformed_oxts_files_name_the_file_and_line(tmp_path, text, message):
    write_sequence(tmp_path / "odometry", sequence_name="06")
    lines = {0: oxts_line(), 1: oxts_line(), 2: text, 3: oxts_line()}
    write_oxts(tmp_path / "raw", "2011_09_30", 20, lines)
    with pytest.raises(DatasetFormatError, match=message):
        KittiOdometrySequence(
            tmp_path / "odometry", "06", speed_source="oxts", raw_root=tmp_path / "raw"
        )
