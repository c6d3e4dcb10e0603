"""Reading and writing trajectories in the KITTI odometry format (3x4 row-major per line).

Readers are strict: a malformed line raises a ValueError that starts with `FILE:LINE:`. Lines are
counted as an editor counts them (split at "\\n" only); blank lines are skipped.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from continual_slam.errors import InputFileError, MissingFileError

# A plain decimal literal in ASCII; Python's float() would also take "1_0", "١" or "infinity".
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
# Largest accepted deviation max|R^T R - I| of a pose's rotation part: text files rounded to
# 6 significant digits stay below 1e-5; a matrix that is not a rotation is far above.
ROTATION_TOLERANCE = 1e-3
_NON_FINITE = {"nan", "inf", "infinity"}


def _parse_number(word: str, where: str) -> float:
    if _NUMBER.fullmatch(word):
        value = float(word)
        if math.isfinite(value):
            return value
    elif word.lower().lstrip("+-") not in _NON_FINITE:
        raise InputFileError(f"{where}: not a number: {word!r}")
    raise InputFileError(f"{where}: non-finite value {word!r}")


def _read_rows(path: str | Path, columns: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(N, columns) values and the (N,) 1-based line number of each row of a text file."""
    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"{what} file {path} does not exist")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line_number = data[: error.start].count(b"\n") + 1
        raise InputFileError(f"{path}:{line_number}: not UTF-8 text") from None
    rows, line_numbers = [], []
    for line_number, line in enumerate(text.split("\n"), start=1):
        words = line.split()
        if not words:
            continue
        where = f"{path}:{line_number}"
        if len(words) != columns:
            raise InputFileError(f"{where}: expected {columns} numbers, got {len(words)}")
        rows.append([_parse_number(word, where) for word in words])
        line_numbers.append(line_number)
    if not rows:
        raise InputFileError(f"{what} file {path} holds no {what}s")
    return np.asarray(rows, np.float64), np.asarray(line_numbers, int)


def _read_poses_with_lines(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    rows, line_numbers = _read_rows(path, 12, "pose")
    T_world_cam = np.tile(np.eye(4), (len(rows), 1, 1))
    T_world_cam[:, :3, :4] = rows.reshape(-1, 3, 4)
    R = T_world_cam[:, :3, :3]
    with np.errstate(over="ignore", invalid="ignore"):  # huge entries: inf or NaN, both bad
        deviation = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(R)
    bad = np.nonzero(~(deviation <= ROTATION_TOLERANCE) | ~(det > 0.0))[0]
    if len(bad):
        raise InputFileError(
            f"{path}:{line_numbers[bad[0]]}: the 3x3 part is not a rotation "
            f"(max |R^T R - I| = {deviation[bad[0]]:.3g}, det = {det[bad[0]]:.3g})"
        )
    return T_world_cam, line_numbers


def read_kitti_poses(path: str | Path) -> np.ndarray:
    """(N, 4, 4) T_world_cam from a KITTI pose file; malformed lines name the file and line."""
    return _read_poses_with_lines(path)[0]


def read_kitti_pose_pair(
    gt_path: str | Path, pred_path: str | Path
) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth and prediction, both (N, 4, 4) T_world_cam with the same N (else ValueError).

    A length mismatch names the first line of the longer file that has no counterpart.
    """
    gt, gt_lines = _read_poses_with_lines(gt_path)
    pred, pred_lines = _read_poses_with_lines(pred_path)
    if len(gt) != len(pred):
        longer, longer_lines, shorter, count = (
            (gt_path, gt_lines, pred_path, len(pred))
            if len(gt) > len(pred)
            else (pred_path, pred_lines, gt_path, len(gt))
        )
        raise InputFileError(
            f"{longer}:{longer_lines[count]}: pose {count + 1} has no counterpart in {shorter}, "
            f"which holds {count} poses"
        )
    return gt, pred


def read_times(path: str | Path, count: int | None = None) -> np.ndarray:
    """(N,) strictly increasing timestamps (s), one per line, as in KITTI's times.txt.

    count: the number of poses the timestamps belong to; a different N is an error.
    """
    rows, line_numbers = _read_rows(path, 1, "timestamp")
    times_s = rows[:, 0]
    not_increasing = np.nonzero(np.diff(times_s) <= 0.0)[0]
    if len(not_increasing):
        i = not_increasing[0] + 1
        raise InputFileError(
            f"{path}:{line_numbers[i]}: timestamp {times_s[i]:.9g} is not after "
            f"the previous one {times_s[i - 1]:.9g}"
        )
    if count is not None and len(times_s) > count:
        raise InputFileError(
            f"{path}:{line_numbers[count]}: timestamp {count + 1} has no pose "
            f"(the trajectory holds {count} poses)"
        )
    if count is not None and len(times_s) < count:
        raise InputFileError(
            f"{path}:{line_numbers[-1]}: the last of {len(times_s)} timestamps, "
            f"but the trajectory holds {count} poses"
        )
    return times_s


def format_kitti_poses(T_world_cam: np.ndarray) -> str:
    """(N, 4, 4) -> the text of a KITTI pose file."""
    rows = np.asarray(T_world_cam, np.float64)[:, :3, :4].reshape(-1, 12)
    return "".join(" ".join(f"{v:.9e}" for v in row) + "\n" for row in rows)
