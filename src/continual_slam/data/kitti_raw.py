"""Speed of KITTI odometry sequences from the KITTI raw OXTS (GPS/IMU) recordings.

The odometry sequences 00-10 are cut from synchronised KITTI raw drives::

    RAW_ROOT/2011_09_30/2011_09_30_drive_0020_sync/oxts/data/0000000000.txt   one line per frame

Each OXTS file holds one line of 30 numbers (lat, lon, alt, roll, pitch, yaw, vn, ve, vf, vl, vu,
...); the speed is the norm of the forward, left and up velocities vf, vl, vu (m/s, 0-based
columns 8-10). The sync drives hold one OXTS file per image, so odometry frame i is raw frame
`RawDrive.first_frame + i`; oxts/timestamps.txt is therefore not needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from continual_slam.data.files import DatasetFormatError, read_number_rows

OXTS_COLUMNS = 30
VELOCITY_COLUMNS = slice(8, 11)  # vf, vl, vu in m/s


@dataclass(frozen=True)
class RawDrive:
    """The KITTI raw drive an odometry sequence was cut from; frames first-last inclusive."""

    date: str
    drive: int
    first_frame: int
    last_frame: int

    @property
    def folder_name(self) -> str:
        return f"{self.date}_drive_{self.drive:04d}_sync"

    @property
    def num_frames(self) -> int:
        return self.last_frame - self.first_frame + 1

    def drive_dir(self, raw_root: str | Path) -> Path:
        return Path(raw_root).expanduser() / self.date / self.folder_name

    def describe(self) -> str:
        return f"{self.folder_name}, frames {self.first_frame}-{self.last_frame}"


#: odometry sequence -> raw drive (KITTI odometry devkit readme); 03 has no raw OXTS data
ODOMETRY_RAW_DRIVES = {
    "00": RawDrive("2011_10_03", 27, 0, 4540),
    "01": RawDrive("2011_10_03", 42, 0, 1100),
    "02": RawDrive("2011_10_03", 34, 0, 4660),
    "04": RawDrive("2011_09_30", 16, 0, 270),
    "05": RawDrive("2011_09_30", 18, 0, 2760),
    "06": RawDrive("2011_09_30", 20, 0, 1100),
    "07": RawDrive("2011_09_30", 27, 0, 1100),
    "08": RawDrive("2011_09_30", 28, 1100, 5170),
    "09": RawDrive("2011_09_30", 33, 0, 1590),
    "10": RawDrive("2011_09_30", 34, 0, 1200),
}


def raw_drive(sequence: str) -> RawDrive:
    """The raw drive of an odometry sequence ("00"-"10", not "03")."""
    if sequence == "03":
        raise DatasetFormatError(
            "KITTI odometry sequence 03 has no OXTS data in KITTI raw; use speed_source=poses "
            "(derived from the ground-truth poses and times)"
        )
    if sequence not in ODOMETRY_RAW_DRIVES:
        raise DatasetFormatError(
            f"KITTI odometry sequence {sequence!r} has no known KITTI raw drive (only "
            f"{', '.join(ODOMETRY_RAW_DRIVES)}); use speed_source=file or speed_source=poses"
        )
    return ODOMETRY_RAW_DRIVES[sequence]


def read_oxts_speed_mps(path: Path) -> float:
    """Speed in m/s, the norm of (vf, vl, vu), of one OXTS file of one line of 30 numbers."""
    rows = read_number_rows(path, OXTS_COLUMNS)
    if len(rows) != 1:
        raise DatasetFormatError(f"{path} holds {len(rows)} OXTS lines, expected one")
    return float(np.linalg.norm(rows[0, VELOCITY_COLUMNS]))


def oxts_speeds_mps(
    raw_root: str | Path, sequence: str, frame_numbers: np.ndarray, sequence_length: int
) -> np.ndarray:
    """(M,) speed in m/s of the odometry frames `frame_numbers` of a sequence whose image folder
    holds `sequence_length` images, from its raw drive's OXTS files under `raw_root`."""
    drive = raw_drive(sequence)
    if sequence_length > drive.num_frames:
        raise DatasetFormatError(
            f"odometry sequence {sequence} has {sequence_length} images but its raw drive "
            f"{drive.describe()} has {drive.num_frames} frames: is this the right sequence?"
        )
    drive_dir = drive.drive_dir(raw_root)
    if not drive_dir.is_dir():
        raise DatasetFormatError(
            f"KITTI raw drive folder {drive_dir} not found (sequence {sequence} is "
            f"{drive.describe()}); raw_root must hold {drive.date}/{drive.folder_name}/"
        )
    oxts_dir = drive_dir / "oxts" / "data"
    paths = [oxts_dir / f"{drive.first_frame + int(i):010d}.txt" for i in frame_numbers]
    missing = [path for path in paths if not path.is_file()]
    if missing:
        raise DatasetFormatError(
            f"{len(missing)} of the {len(paths)} OXTS files for sequence {sequence} "
            f"({drive.describe()}) are missing, the first {missing[0]}"
        )
    return np.array([read_oxts_speed_mps(path) for path in paths])
