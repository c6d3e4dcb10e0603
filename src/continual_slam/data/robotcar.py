"""A scene of an Oxford RobotCar traversal in the official layout, read frame by frame.

Layout (as the dataset and its SDK ship it; nothing is converted or written)::

    ROOT/<traversal>/stereo/centre/<timestamp_us>.png  raw Bayer mosaics (GBRG), one channel
    ROOT/<traversal>/stereo.timestamps                 lines "timestamp_us chunk"
    ROOT/<traversal>/gps/ins.csv                       INS: header + rows (velocity -> speed)
    ROOT/models/stereo_narrow_left.txt                 SDK camera model: "fx fy cx cy", then the
                                                       4x4 G_camera_image
    ROOT/models/stereo_narrow_left_distortion_lut.bin  SDK undistortion table (when undistorting)
    ROOT/extrinsics/stereo.txt, ins.txt                SDK extrinsics "x y z roll pitch yaw"
    rtk.csv (path configurable)                        RTK ground truth: the columns of ins.csv
                                                       without ins_status

Frame numbers are line numbers (from 0) of stereo.timestamps. The centre camera of the Bumblebee
uses the stereo_narrow_left model (as the SDK's CameraModel does).

Frames, as the SDK defines them (python/transform.py, camera_model.py and
project_laser_into_camera.py): world is local north-east-down (northing, easting, down); vehicle,
INS and the SDK camera frame ("sdkcam") are x forward, y right, z down; "x y z roll pitch yaw" is
the transform with R = Rz(yaw) Ry(pitch) Rx(roll). extrinsics/ins.txt is T_vehicle_ins (the SDK
inverts it to go from INS to vehicle), while extrinsics/stereo.txt is T_sdkcam_vehicle (the SDK
applies it to vehicle points as G_camera_vehicle); the model's G_camera_image is T_sdkcam_cam with
cam the image convention x right, y down, z forward. Ground truth is T_world_cam in that image
convention, with world the camera frame of the scene's first frame.
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import torch
from scipy.spatial.transform import Rotation, Slerp

from continual_slam.data.files import (
    CorruptImageError,
    DatasetFormatError,
    check_increasing,
    read_number_rows,
    read_raw_image,
    to_rgb_float,
)
from continual_slam.data.frame_range import select_frames
from continual_slam.data.resize import ImageFit
from continual_slam.data.scene import SceneDataset
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

CAMERA_MODEL = "stereo_narrow_left"  # the model of the centre camera
INS_VELOCITY_COLUMNS = ("velocity_north", "velocity_east", "velocity_down")
RTK_POSE_COLUMNS = ("northing", "easting", "down", "roll", "pitch", "yaw")


# --- SDK conventions ------------------------------------------------------------------------------


def rotation_from_rpy(rpy: np.ndarray) -> Rotation:
    """(..., 3) roll, pitch, yaw in radians -> rotations R = Rz(yaw) Ry(pitch) Rx(roll)."""
    # scipy's extrinsic "xyz" turns about x first, then y, then z: Rz @ Ry @ Rx.
    return Rotation.from_euler("xyz", rpy)


def transform_from_xyzrpy(xyzrpy: np.ndarray) -> np.ndarray:
    """(6,) "x y z roll pitch yaw" -> (4, 4) T with the rotation of `rotation_from_rpy`."""
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(xyzrpy[3:]).as_matrix()
    T[:3, 3] = xyzrpy[:3]
    return T


def debayer_gbrg(mosaic: np.ndarray) -> np.ndarray:
    """(H, W) GBRG Bayer mosaic -> (H, W, 3) BGR of the same dtype, bilinear (as the SDK).

    OpenCV's legacy Bayer codes name the second and third pixel of the second row, which shifts
    them by one against the usual name of the pattern: GBRG is OpenCV's "GR".
    """
    return cv2.cvtColor(mosaic, cv2.COLOR_BayerGR2BGR)


def remap_with_lut(image: np.ndarray, source_x: np.ndarray, source_y: np.ndarray) -> np.ndarray:
    """(H, W[, C]) image sampled bilinearly at the (H, W) source coordinates; outside is 0.

    Pixel centres sit at integer coordinates, as in the SDK's LUT (its MATLAB code adds 1).
    """
    return cv2.remap(
        image, source_x, source_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )


_INT64 = np.iinfo(np.int64)


def _int64(word: str) -> int:
    """int(word), refusing what numpy's int64 cannot hold (ValueError)."""
    value = int(word)
    if not _INT64.min <= value <= _INT64.max:
        raise ValueError(f"{word} does not fit in 64 bits")
    return value


# --- reading the files ----------------------------------------------------------------------------


def read_stereo_timestamps(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(N,) int64 timestamps in microseconds and (N,) int64 chunk numbers of stereo.timestamps."""
    if not path.is_file():
        raise DatasetFormatError(f"timestamps file {path} not found")
    timestamps_us, chunks = [], []
    for line_number, line in enumerate(path.read_text().rstrip().splitlines(), start=1):
        words = line.split()
        if len(words) != 2:
            raise DatasetFormatError(
                f"{path}, line {line_number}: expected 'timestamp_us chunk', got {line.strip()!r}"
            )
        try:
            timestamps_us.append(_int64(words[0]))
            chunks.append(_int64(words[1]))
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: not a 64-bit integer in {line.strip()!r}"
            ) from None
    if not timestamps_us:
        raise DatasetFormatError(f"{path} lists no images")
    timestamps_us = np.asarray(timestamps_us, np.int64)
    check_increasing(timestamps_us, path)
    return timestamps_us, np.asarray(chunks, np.int64)


def read_csv_columns(path: Path, columns: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(M,) int64 "timestamp" in microseconds and (M, len(columns)) float64 of a RobotCar CSV.

    The first line is the header; other columns (ins_status, utm_zone, ...) are not parsed.
    """
    if not path.is_file():
        raise DatasetFormatError(f"{path} not found")
    lines = path.read_text().rstrip().splitlines()
    header = [name.strip() for name in next(csv.reader(lines[:1]), [])]
    missing = [name for name in ("timestamp", *columns) if name not in header]
    if missing:
        raise DatasetFormatError(
            f"{path}, line 1: missing column(s) {', '.join(missing)}; the header has "
            f"{', '.join(header) or 'nothing'}"
        )
    time_index = header.index("timestamp")
    value_indices = [header.index(name) for name in columns]
    timestamps_us, values = [], []
    for line_number, row in enumerate(csv.reader(lines[1:]), start=2):
        if len(row) != len(header):
            raise DatasetFormatError(
                f"{path}, line {line_number}: {len(row)} fields, the header names {len(header)}"
            )
        try:
            timestamps_us.append(_int64(row[time_index]))
            values.append([float(row[i]) for i in value_indices])
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: not a number in {','.join(row)!r}"
            ) from None
        if not np.isfinite(values[-1]).all():
            raise DatasetFormatError(f"{path}, line {line_number}: non-finite value")
    if len(timestamps_us) < 2:
        raise DatasetFormatError(f"{path} needs at least two rows to interpolate")
    timestamps_us = np.asarray(timestamps_us, np.int64)
    check_increasing(timestamps_us, path, first_line=2)
    return timestamps_us, np.asarray(values, np.float64)


def read_extrinsics(path: Path) -> np.ndarray:
    """(4, 4) transform of an SDK extrinsics file (one line "x y z roll pitch yaw")."""
    rows = read_number_rows(path, 6)
    if len(rows) != 1:
        raise DatasetFormatError(f"{path} must hold one line 'x y z roll pitch yaw'")
    return transform_from_xyzrpy(rows[0])


def read_camera_model(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(4,) fx, fy, cx, cy in pixels and (4, 4) T_sdkcam_cam (G_camera_image) of an SDK model."""
    if not path.is_file():
        raise DatasetFormatError(f"camera model {path} not found")
    rows = []
    for line_number, line in enumerate(path.read_text().rstrip().splitlines(), start=1):
        try:
            values = [float(word) for word in line.split()]
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: not a number in {line.strip()!r}"
            ) from None
        if len(values) != 4 or not np.isfinite(values).all():
            raise DatasetFormatError(f"{path}, line {line_number}: expected 4 finite numbers")
        rows.append(values)
    if len(rows) != 5:
        raise DatasetFormatError(
            f"{path} has {len(rows)} lines; expected 'fx fy cx cy' and a 4x4 G_camera_image"
        )
    T_sdkcam_cam = np.asarray(rows[1:])
    rotation = T_sdkcam_cam[:3, :3]
    rigid = np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) and np.allclose(
        T_sdkcam_cam[3], [0, 0, 0, 1]
    )
    if not rigid or np.linalg.det(rotation) < 0:
        raise DatasetFormatError(f"{path}, lines 2-5: G_camera_image is not a rigid transform")
    return np.asarray(rows[0]), T_sdkcam_cam


def read_distortion_lut(path: Path, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float32 source x and source y per undistorted pixel of an SDK LUT file.

    The file is float64 [2, H * W]: row 0 the x (u), row 1 the y (v) of each pixel in row-major
    order, pixel centres at integer coordinates.
    """
    if not path.is_file():
        raise DatasetFormatError(f"undistortion table {path} not found (undistort=false skips it)")
    lut = np.fromfile(path, np.float64)
    if lut.size != 2 * height * width:
        raise DatasetFormatError(
            f"{path} holds {lut.size} numbers; images of {width}x{height} need {2 * height * width}"
        )
    if not np.isfinite(lut).all():
        raise DatasetFormatError(f"{path} holds non-finite values")
    source = lut.reshape(2, height, width).astype(np.float32)
    return source[0], source[1]


# --- interpolation to the image times -------------------------------------------------------------


def check_covers(table_times_us: np.ndarray, query_us: np.ndarray, path: Path) -> None:
    """Raise naming `path` when its time range does not cover every query time."""
    if query_us.min() < table_times_us[0] or query_us.max() > table_times_us[-1]:
        raise DatasetFormatError(
            f"{path} covers {table_times_us[0]}-{table_times_us[-1]} us, but the scene's images "
            f"span {query_us.min()}-{query_us.max()} us; choose frames inside it"
        )


def interpolate_speed_mps(
    times_us: np.ndarray, velocity_ned_mps: np.ndarray, query_us: np.ndarray
) -> np.ndarray:
    """(N,) norm of the (M, 3) velocities interpolated linearly to the (N,) query times."""
    t0 = times_us[0]
    components = [
        np.interp(query_us - t0, times_us - t0, velocity_ned_mps[:, axis]) for axis in range(3)
    ]
    return np.linalg.norm(np.stack(components, axis=1), axis=1)


def interpolate_poses(times_us: np.ndarray, xyzrpy: np.ndarray, query_us: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T_world_ins at the query times from (M, 6) poses: positions linear, slerp."""
    t0 = times_us[0]
    times_s = (times_us - t0) * 1e-6
    query_s = (query_us - t0) * 1e-6
    T = np.tile(np.eye(4), (len(query_us), 1, 1))
    for axis in range(3):
        T[:, axis, 3] = np.interp(query_s, times_s, xyzrpy[:, axis])
    T[:, :3, :3] = Slerp(times_s, rotation_from_rpy(xyzrpy[:, 3:]))(query_s).as_matrix()
    return T


def camera_poses(
    T_world_ins: np.ndarray, T_sdkcam_ins: np.ndarray, T_sdkcam_cam: np.ndarray
) -> np.ndarray:
    """(N, 4, 4) T_world_cam in the image convention, world = the first camera's frame."""
    T_world_cam = T_world_ins @ np.linalg.inv(T_sdkcam_ins) @ T_sdkcam_cam
    return np.linalg.inv(T_world_cam[0]) @ T_world_cam


# --- the dataset ----------------------------------------------------------------------------------


@DATASETS.register("robotcar")
class RobotCarScene(SceneDataset):
    """Frames of one RobotCar traversal's centre camera, debayered, optionally undistorted.

    root: the folder holding <traversal>/, models/ and extrinsics/; traversal: e.g.
    "2015-08-12-15-04-18"; first_frame, last_frame (inclusive, None: the last), stride: which
    lines of stereo.timestamps the scene uses; height / width: output size (None: native);
    resize_policy: "resize" or "crop" (`continual_slam.data.resize.ImageFit`); crop_bottom_px:
    rows cut from the bottom first (the car's bonnet; K is unchanged); undistort: remap with the
    SDK's LUT; models_dir, extrinsics_dir: None for ROOT/models, ROOT/extrinsics (relative paths
    are below ROOT); rtk_path: ground truth file ("{traversal}" is substituted, relative paths are
    below ROOT) or None for none; environment: the domain label.

    Attributes: times_s, speeds_mps (N,); timestamps_us, frame_numbers (N,) int64; K (3, 3) at
    height x width; ground_truth_T_world_cam (N, 4, 4) or None; environment, scene_name,
    speed_source_description.
    """

    def __init__(
        self,
        root: str | Path,
        traversal: str,
        first_frame: int = 0,
        last_frame: int | None = None,
        stride: int = 1,
        height: int | None = None,
        width: int | None = None,
        resize_policy: str = "resize",
        crop_bottom_px: int = 0,
        undistort: bool = True,
        models_dir: str | Path | None = None,
        extrinsics_dir: str | Path | None = None,
        rtk_path: str | None = None,
        environment: str = "robotcar",
    ) -> None:
        self.root = Path(root).expanduser()
        self.traversal = str(traversal)
        self.environment = environment
        traversal_dir = self.root / self.traversal
        if not traversal_dir.is_dir():
            raise DatasetFormatError(f"traversal folder {traversal_dir} not found")
        self.image_dir = traversal_dir / "stereo" / "centre"
        if not self.image_dir.is_dir():
            raise DatasetFormatError(f"image folder {self.image_dir} not found")

        timestamps_path = traversal_dir / "stereo.timestamps"
        all_timestamps_us, chunks = read_stereo_timestamps(timestamps_path)
        self.frame_numbers = select_frames(len(all_timestamps_us), first_frame, last_frame, stride)
        self.timestamps_us = all_timestamps_us[self.frame_numbers]
        self.times_s = self.timestamps_us * 1e-6
        self.scene_name = (
            f"{environment}_{self.traversal}_{self.frame_numbers[0]}-{self.frame_numbers[-1]}"
        )
        self.image_paths = [self.image_dir / f"{t}.png" for t in self.timestamps_us]
        self._check_images(timestamps_path, all_timestamps_us, chunks)

        ins_path = traversal_dir / "gps" / "ins.csv"
        ins_times_us, velocity_ned_mps = read_csv_columns(ins_path, INS_VELOCITY_COLUMNS)
        check_covers(ins_times_us, self.timestamps_us, ins_path)
        self.speeds_mps = interpolate_speed_mps(ins_times_us, velocity_ned_mps, self.timestamps_us)
        self.speed_source_description = "ins"

        models_dir = self._below_root("models" if models_dir is None else models_dir)
        fx_fy_cx_cy, T_sdkcam_cam = read_camera_model(models_dir / f"{CAMERA_MODEL}.txt")
        mosaic = read_raw_image(self.image_paths[0])
        self.mosaic_size = self._check_mosaic(mosaic, self.image_paths[0], None)
        self.source_xy = (
            read_distortion_lut(
                models_dir / f"{CAMERA_MODEL}_distortion_lut.bin", *self.mosaic_size
            )
            if undistort
            else None
        )
        if not 0 <= crop_bottom_px < self.mosaic_size[0]:
            raise ValueError(
                f"crop_bottom_px must lie in 0-{self.mosaic_size[0] - 1}, got {crop_bottom_px}"
            )
        self.crop_bottom_px = int(crop_bottom_px)
        native_size = (self.mosaic_size[0] - self.crop_bottom_px, self.mosaic_size[1])
        self.height = int(height) if height is not None else native_size[0]
        self.width = int(width) if width is not None else native_size[1]
        self.fit = ImageFit(native_size, (self.height, self.width), resize_policy)
        fx, fy, cx, cy = fx_fy_cx_cy
        K_native = torch.tensor([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=torch.float64)
        self.K = self.fit.intrinsics(K_native).float()

        self.ground_truth_T_world_cam = (
            None
            if rtk_path is None
            else self._ground_truth(
                self._below_root(rtk_path.format(traversal=self.traversal)),
                self._below_root("extrinsics" if extrinsics_dir is None else extrinsics_dir),
                T_sdkcam_cam,
            )
        )

    # --- construction helpers ----------------------------------------------------------------

    def _below_root(self, path: str | Path) -> Path:
        path = Path(path).expanduser()
        return path if path.is_absolute() else self.root / path

    def _check_images(
        self, timestamps_path: Path, all_timestamps_us: np.ndarray, chunks: np.ndarray
    ) -> None:
        """Every image the scene uses exists; every image in the folder is listed."""
        listed = {f"{t}.png" for t in all_timestamps_us}
        unlisted = sorted(
            entry.name
            for entry in self.image_dir.iterdir()
            if entry.suffix == ".png" and entry.name not in listed
        )
        if unlisted:
            raise DatasetFormatError(
                f"{self.image_dir / unlisted[0]} (and {len(unlisted) - 1} more) is not listed in "
                f"{timestamps_path}: the images and the timestamps file do not match"
            )
        missing = [i for i, path in enumerate(self.image_paths) if not path.is_file()]
        if missing:
            frame = int(self.frame_numbers[missing[0]])
            raise DatasetFormatError(
                f"{self.image_paths[missing[0]]} not found ({len(missing)} of the scene's "
                f"{len(self)} images are missing); {timestamps_path}, line {frame + 1} places it "
                f"in chunk {chunks[frame]}: download that chunk or choose other frames"
            )

    def _check_mosaic(
        self, mosaic: np.ndarray, path: Path, expected: tuple[int, int] | None
    ) -> tuple[int, int]:
        """(H, W) of a single-channel Bayer mosaic; CorruptImageError if it is not one."""
        if mosaic.ndim != 2:
            raise CorruptImageError(
                f"{path} has {mosaic.shape[2]} channels; expected a raw one-channel Bayer mosaic"
            )
        if expected is not None and mosaic.shape != expected:
            raise CorruptImageError(
                f"{path} is {mosaic.shape[1]}x{mosaic.shape[0]}, the scene's first image "
                f"{expected[1]}x{expected[0]}"
            )
        return mosaic.shape

    def _ground_truth(
        self, rtk_path: Path, extrinsics_dir: Path, T_sdkcam_cam: np.ndarray
    ) -> np.ndarray:
        """(N, 4, 4) T_world_cam from the RTK poses, world = the first frame's camera."""
        rtk_times_us, xyzrpy = read_csv_columns(rtk_path, RTK_POSE_COLUMNS)
        check_covers(rtk_times_us, self.timestamps_us, rtk_path)
        T_sdkcam_vehicle = read_extrinsics(extrinsics_dir / "stereo.txt")
        T_vehicle_ins = read_extrinsics(extrinsics_dir / "ins.txt")
        T_world_ins = interpolate_poses(rtk_times_us, xyzrpy, self.timestamps_us)
        return camera_poses(T_world_ins, T_sdkcam_vehicle @ T_vehicle_ins, T_sdkcam_cam)

    # --- the dataset -------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.image_paths)

    def __getitem__(self, index: int) -> Frame:
        index = self.position(index)
        path = self.image_paths[index]
        mosaic = read_raw_image(path)
        self._check_mosaic(mosaic, path, self.mosaic_size)
        image = to_rgb_float(debayer_gbrg(mosaic))
        if self.source_xy is not None:
            image = remap_with_lut(image, *self.source_xy)
        image = self.fit.image(image[: self.mosaic_size[0] - self.crop_bottom_px])
        return self.make_frame(index, image)
