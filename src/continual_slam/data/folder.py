"""A scene from your own camera: a folder of images with intrinsics, timestamps and speed.

Layout (file names are the defaults; each is a constructor argument, relative to ROOT)::

    ROOT/images/*.png|*.jpg     the frames, in the order of their sorted file names
    ROOT/intrinsics.yaml        fx, fy, cx, cy in pixels at the images' size (optional: width,
                                height, checked against the images)
    ROOT/times.txt              one timestamp in seconds per image (or a constant `fps`)
    ROOT/speed.csv              a header "timestamp_s,speed_mps" (any order) and its rows, on the
                                clock of times.txt, interpolated linearly to the images' times
                                (or a constant `speed_mps`)
    ROOT/poses.txt              optional ground truth: camera-to-world 3x4 per image (KITTI)

The images must be undistorted (pinhole); intrinsics are rescaled to the configured size.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
import yaml

from continual_slam.data.files import (
    DatasetFormatError,
    check_increasing,
    read_number_rows,
    read_rgb_image,
)
from continual_slam.data.frame_range import select_frames
from continual_slam.data.resize import ImageFit
from continual_slam.data.scene import SceneDataset
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
INTRINSICS_KEYS = ("fx", "fy", "cx", "cy")


def read_intrinsics(path: Path) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(3, 3) K in pixels and the (height, width) it declares (None if it declares none)."""
    if not path.is_file():
        raise DatasetFormatError(f"intrinsics file {path} not found")
    try:
        values = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise DatasetFormatError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(values, dict):
        raise DatasetFormatError(f"{path} must map {', '.join(INTRINSICS_KEYS)} to numbers")
    missing = [key for key in INTRINSICS_KEYS if key not in values]
    if missing:
        raise DatasetFormatError(f"{path} lacks the key(s) {', '.join(missing)}")
    numbers = {}
    for key in (*INTRINSICS_KEYS, "width", "height"):
        if key not in values:
            continue
        value = values[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DatasetFormatError(f"{path}: {key} must be a number, got {value!r}")
        positive = key not in ("cx", "cy")
        if not np.isfinite(value) or (positive and value <= 0):
            wanted = "positive" if positive else "finite"
            raise DatasetFormatError(f"{path}: {key} must be {wanted}, got {value}")
        numbers[key] = float(value)
    K = np.array([[numbers["fx"], 0, numbers["cx"]], [0, numbers["fy"], numbers["cy"]], [0, 0, 1]])
    if ("width" in numbers) != ("height" in numbers):
        raise DatasetFormatError(f"{path}: give both width and height, or neither")
    size = (int(numbers["height"]), int(numbers["width"])) if "width" in numbers else None
    return K, size


SPEED_COLUMNS = ("timestamp_s", "speed_mps")


def read_speed_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(times_s (M,), speeds_mps (M,)) of a speed CSV; timestamps must increase and speeds be
    non-negative.

    The first line is a header naming the columns `timestamp_s` and `speed_mps` (in any order,
    other columns ignored); a file whose first line is a row of two numbers has no header: its
    columns are read as timestamp_s, speed_mps, and a warning says so. A first line that is
    neither is an error naming it."""
    if not path.is_file():
        raise DatasetFormatError(f"speed file {path} not found")
    lines = [(n, line) for n, line in enumerate(path.read_text().splitlines(), 1) if line.strip()]
    if not lines:
        raise DatasetFormatError(f"{path} is empty: it needs rows of timestamp_s, speed_mps")
    columns = _speed_columns(path, *lines[0])
    if columns is None:
        log.warning(
            "%s has no header line: its columns are read as timestamp_s, speed_mps (a first line "
            "'timestamp_s,speed_mps' names them)",
            path,
        )
        columns, header_cells = (0, 1), 2
    else:
        header_cells = len(lines.pop(0)[1].split(","))
    rows = []
    for line_number, line in lines:
        cells = [cell.strip() for cell in line.split(",")]
        if len(cells) != header_cells:
            raise DatasetFormatError(
                f"{path}, line {line_number}: expected {header_cells} columns "
                f"({'the header' if header_cells > 2 else 'timestamp_s, speed_mps'}'s), "
                f"got {len(cells)}"
            )
        try:
            row = [float(cells[column]) for column in columns]
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: not a number in {line.strip()!r}"
            ) from None
        if not np.isfinite(row).all():
            raise DatasetFormatError(f"{path}, line {line_number}: non-finite value")
        if row[1] < 0:
            raise DatasetFormatError(f"{path}, line {line_number}: speed must not be negative")
        if rows and row[0] <= rows[-1][0]:
            raise DatasetFormatError(f"{path}, line {line_number}: timestamps must increase")
        rows.append(row)
    if len(rows) < 2:
        raise DatasetFormatError(f"{path} needs at least two rows of timestamp_s, speed_mps")
    table = np.asarray(rows)
    return table[:, 0], table[:, 1]


def _all_numbers(cells: list[str]) -> bool:
    try:
        [float(cell) for cell in cells]
    except ValueError:
        return False
    return True


def _speed_columns(path: Path, line_number: int, line: str) -> tuple[int, int] | None:
    """The positions of timestamp_s and speed_mps named by a header line; None when the line
    is a row of two numbers (no header)."""
    cells = [cell.strip() for cell in line.split(",")]
    if len(cells) == 2 and _all_numbers(cells):
        return None
    missing = [name for name in SPEED_COLUMNS if name not in cells]
    if not missing:
        return cells.index(SPEED_COLUMNS[0]), cells.index(SPEED_COLUMNS[1])
    raise DatasetFormatError(
        f"{path}, line {line_number}: {line.strip()!r} is neither a header naming the columns "
        f"timestamp_s and speed_mps (it lacks {', '.join(missing)}) nor a row of two numbers"
    )


def read_ground_truth(path: Path, count: int, expected: str) -> np.ndarray:
    """(count, 4, 4) T_world_cam from a KITTI poses file with `count` rows; `expected` says in
    the error what the count is of (e.g. "DIR 120 images")."""
    rows = read_number_rows(path, 12)
    if len(rows) != count:
        raise DatasetFormatError(f"{path} has {len(rows)} poses but {expected}")
    T_world_cam = np.tile(np.eye(4), (count, 1, 1))
    T_world_cam[:, :3, :] = rows.reshape(-1, 3, 4)
    return T_world_cam


def speeds_at(
    times_s: np.ndarray, path: Path | None, speed_mps: float | None, what: str
) -> tuple[np.ndarray, str]:
    """(N,) speed in m/s at `times_s` and where it comes from: interpolated linearly from the
    speed CSV at `path` (which must cover them; `what` names them in the error), or the
    constant `speed_mps` when path is None."""
    if path is None:
        if not speed_mps >= 0:
            raise ValueError(f"speed_mps must be non-negative, got {speed_mps}")
        return np.full(len(times_s), float(speed_mps)), f"constant {float(speed_mps)} m/s"
    sample_times_s, sample_speeds_mps = read_speed_csv(path)
    start_s, end_s = times_s[0], times_s[-1]
    if sample_times_s[0] > start_s or sample_times_s[-1] < end_s:
        raise DatasetFormatError(
            f"{path} covers {sample_times_s[0]:.6f}-{sample_times_s[-1]:.6f} s, but the "
            f"{what} span {start_s:.6f}-{end_s:.6f} s"
        )
    speeds_mps = np.interp(times_s, sample_times_s, sample_speeds_mps)
    return speeds_mps, f"file ({path.name}, interpolated)"


def _exactly_one(file_key: str, file: str | None, constant_key: str, constant) -> None:
    """A value comes from a file or from a constant, never both or neither."""
    if file is None and constant is None:
        raise ValueError(f"give {file_key} (a file relative to root) or a constant {constant_key}")
    if file is not None and constant is not None:
        raise ValueError(
            f"give {file_key} or {constant_key}, not both: "
            f"dataset.{file_key}=null dataset.{constant_key}=... uses the constant"
        )


@DATASETS.register("folder")
class FolderScene(SceneDataset):
    """One scene from a folder of images; items are Frames in file-name order.

    root: the scene folder; images, intrinsics, times, speed, poses: paths relative to root
    (times=None: timestamps i / fps; speed=None: the constant speed_mps; poses=None: no ground
    truth); height / width: output size (None: the images' size); resize_policy: "resize" or
    "crop" (`continual_slam.data.resize.ImageFit`); environment: the domain label;
    scene_name: None for the folder's name; first_frame, last_frame (inclusive), stride: the
    images used.

    Attributes, over the N used images: frame_numbers (N,) their positions in the sorted image
    list; times_s, speeds_mps (N,); K (3, 3) at height x width; ground_truth_T_world_cam
    (N, 4, 4) or None; environment, scene_name, speed_source_description.
    """

    def __init__(
        self,
        root: str | Path,
        images: str = "images",
        intrinsics: str = "intrinsics.yaml",
        times: str | None = "times.txt",
        fps: float | None = None,
        speed: str | None = "speed.csv",
        speed_mps: float | None = None,
        poses: str | None = None,
        height: int | None = None,
        width: int | None = None,
        resize_policy: str = "resize",
        environment: str = "own_camera",
        scene_name: str | None = None,
        first_frame: int = 0,
        last_frame: int | None = None,
        stride: int = 1,
    ) -> None:
        self.root = Path(root).expanduser()
        if not self.root.is_dir():
            raise DatasetFormatError(f"scene folder {self.root} not found")
        self.environment = environment
        self.scene_name = scene_name or self.root.name
        image_dir = self.root / images
        if not image_dir.is_dir():
            raise DatasetFormatError(f"image folder {image_dir} not found")
        all_image_paths = sorted(
            path for path in image_dir.iterdir() if path.suffix.lower() in IMAGE_SUFFIXES
        )
        if not all_image_paths:
            raise DatasetFormatError(f"no PNG or JPEG images in {image_dir}")
        count = len(all_image_paths)
        self.frame_numbers = select_frames(count, first_frame, last_frame, stride)
        self.image_paths = [all_image_paths[i] for i in self.frame_numbers]

        all_times_s = self._times(times, fps, count)
        self.times_s = all_times_s[self.frame_numbers]
        self.speeds_mps, self.speed_source_description = self._speeds(speed, speed_mps)
        self.ground_truth_T_world_cam = None
        if poses is not None:
            T_world_cam = read_ground_truth(self.root / poses, count, f"{image_dir} {count} images")
            self.ground_truth_T_world_cam = T_world_cam[self.frame_numbers]

        K_native, declared_size = read_intrinsics(self.root / intrinsics)
        self.native_size = tuple(read_rgb_image(self.image_paths[0]).shape[:2])
        if declared_size is not None and declared_size != self.native_size:
            raise DatasetFormatError(
                f"{self.root / intrinsics} is for {declared_size[1]}x{declared_size[0]} images, "
                f"but {self.image_paths[0]} is {self.native_size[1]}x{self.native_size[0]}"
            )
        size = (
            int(height) if height is not None else self.native_size[0],
            int(width) if width is not None else self.native_size[1],
        )
        self.fit = ImageFit(self.native_size, size, resize_policy)
        self.K = self.fit.intrinsics(torch.as_tensor(K_native)).float()

    def _times(self, times: str | None, fps: float | None, count: int) -> np.ndarray:
        """(count,) timestamps in seconds of all images."""
        _exactly_one("times", times, "fps", fps)
        if fps is not None:
            if not fps > 0:
                raise ValueError(f"fps must be positive, got {fps}")
            return np.arange(count) / float(fps)
        path = self.root / times
        times_s = read_number_rows(path, 1)[:, 0]
        if len(times_s) != count:
            raise DatasetFormatError(
                f"{path} has {len(times_s)} timestamps but there are {count} images"
            )
        check_increasing(times_s, path)
        return times_s

    def _speeds(self, speed: str | None, speed_mps: float | None) -> tuple[np.ndarray, str]:
        """(N,) speed in m/s at the used images' times, and where it comes from."""
        _exactly_one("speed", speed, "speed_mps", speed_mps)
        path = None if speed is None else self.root / speed
        return speeds_at(self.times_s, path, speed_mps, "images")

    def __len__(self) -> int:
        return len(self.image_paths)

    def __getitem__(self, index: int) -> Frame:
        index = self.position(index)
        image = read_rgb_image(self.image_paths[index], tuple(self.native_size))
        return self.make_frame(index, self.fit.image(image))
