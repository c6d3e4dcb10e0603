"""A sequence in the KITTI odometry layout, read frame by frame.

Layout (what the KITTI odometry benchmark ships, plus two optional synthetic extras)::

    ROOT/sequences/XX/image_2/NNNNNN.png   colour images (or image_0/: grayscale, -> 3 channels)
    ROOT/sequences/XX/calib.txt            rows "P0: 12 numbers" ... (3x4 projection matrices)
    ROOT/sequences/XX/times.txt            one timestamp in seconds per image
    ROOT/sequences/XX/speed.txt            optional: speed in m/s per image
    ROOT/sequences/XX/depth/NNNNNN.npy     optional: float32 z-depth in metres (inf: sky)
    ROOT/poses/XX.txt                      optional ground truth: camera-to-world 3x4 per image

Instead of depth/, ground-truth depth can come from KITTI's annotated depth maps (depth_root,
`continual_slam.data.kitti_depth`) for sequences cut from a KITTI raw drive (00-10 but 03), colour
camera only: odometry frame i is raw frame `RawDrive.first_frame + i`, and frames KITTI did not
annotate (the first and last 5 of each drive) have no depth.

Intrinsics come from the P row of the image folder's camera (P2 for image_2, P0 for image_0),
rescaled to the configured image size. Images are decoded lazily, one per item. Speed comes from
speed.txt, from the ground-truth poses and times, or from the KITTI raw OXTS recordings
(`continual_slam.data.kitti_raw`).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from continual_slam.data.files import (
    DatasetFormatError,
    check_increasing,
    read_number_rows,
    read_rgb_image,
)
from continual_slam.data.frame_range import select_frames
from continual_slam.data.kitti_depth import kitti_depth_path, read_kitti_depth_png
from continual_slam.data.kitti_raw import ODOMETRY_RAW_DRIVES, oxts_speeds_mps, raw_drive
from continual_slam.data.resize import ImageFit
from continual_slam.data.scene import SceneDataset
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

log = logging.getLogger(__name__)

SPEED_SOURCES = ("file", "poses", "oxts")
CAMERAS = {"image_2": "P2", "image_0": "P0"}
SPEED_DESCRIPTIONS = {"file": "file", "poses": "poses (derived from ground truth; not a sensor)"}


def read_calibration(path: Path) -> dict[str, np.ndarray]:
    """Projection matrices (3, 4) by name ("P0" ... "P3") of a KITTI calib.txt."""
    if not path.is_file():
        raise DatasetFormatError(f"calibration file {path} not found")
    matrices = {}
    for line_number, line in enumerate(path.read_text().splitlines(), start=1):
        key, colon, rest = line.partition(":")
        key = key.strip()
        if not colon or not (key.startswith("P") and key[1:].isdigit()):
            continue  # other rows (Tr, R0_rect, ...) are not needed here
        try:
            values = [float(word) for word in rest.split()]
        except ValueError:
            raise DatasetFormatError(
                f"{path}, line {line_number}: row {key} holds a value that is not a number"
            ) from None
        if len(values) != 12:
            raise DatasetFormatError(
                f"{path}, line {line_number}: row {key} needs 12 numbers, got {len(values)}"
            )
        matrices[key] = np.asarray(values).reshape(3, 4)
    return matrices


def speeds_from_poses(T_world_cam: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """(N,) speed in m/s by central differences of positions over time (one-sided at ends)."""
    if len(times_s) < 2:
        raise ValueError("deriving speed from poses needs at least two frames")
    positions = T_world_cam[:, :3, 3]
    return np.linalg.norm(np.gradient(positions, times_s, axis=0), axis=1)


@DATASETS.register("kitti")
class KittiOdometrySequence(SceneDataset):
    """One sequence in the KITTI odometry layout; items are Frames in frame order.

    root: the folder holding sequences/ and poses/; sequence: "06" (ints are zero-padded);
    height / width: output image size (None: the files' size); camera: "auto" (image_2 if
    present, else image_0), "image_2" or "image_0"; speed_source: "file" (speed.txt), "poses"
    (derived from ground-truth poses and times) or "oxts" (KITTI raw, sequences 00-10 but 03,
    needs raw_root: the KITTI raw folder holding the date folders); environment: the label of
    the domain the scene belongs to (continual learning keeps one replay share per label);
    resize_policy: "resize" or "crop" (`continual_slam.data.resize.ImageFit`); first_frame,
    last_frame (inclusive, None: the last), stride: the files' frames the scene uses;
    depth_root: None (ground-truth depth from depth/*.npy, if present) or the folder of KITTI's
    annotated depth holding the drive folders (e.g. the depth benchmark's train/), for image_2.

    Attributes, over the N used frames: frame_numbers (N,) their numbers in the sequence's files
    (item i and row i of every array belong to frame_numbers[i]); times_s, speeds_mps (N,);
    K (3, 3) at height x width; ground_truth_T_world_cam (N, 4, 4) or None; environment,
    scene_name; speed_source_description (for metrics.json).
    """

    def __init__(
        self,
        root: str | Path,
        sequence: str | int,
        height: int | None = None,
        width: int | None = None,
        camera: str = "auto",
        speed_source: str = "file",
        environment: str = "kitti",
        resize_policy: str = "resize",
        raw_root: str | Path | None = None,
        first_frame: int = 0,
        last_frame: int | None = None,
        stride: int = 1,
        depth_root: str | Path | None = None,
    ) -> None:
        self.root = Path(root).expanduser()
        self.sequence = f"{sequence:02d}" if isinstance(sequence, int) else str(sequence)
        self.environment = environment
        self.scene_name = f"{environment}_{self.sequence}"
        sequence_dir = self.root / "sequences" / self.sequence
        if not sequence_dir.is_dir():
            raise DatasetFormatError(f"sequence folder {sequence_dir} not found")
        self.image_dir = self._image_dir(sequence_dir, camera)
        all_image_paths = sorted(self.image_dir.glob("*.png"))
        if not all_image_paths:
            raise DatasetFormatError(f"no PNG images in {self.image_dir}")
        count = len(all_image_paths)
        self.frame_numbers = select_frames(count, first_frame, last_frame, stride)
        self.image_paths = [all_image_paths[i] for i in self.frame_numbers]

        all_times_s = self._column(sequence_dir / "times.txt", count, required=True)
        check_increasing(all_times_s, sequence_dir / "times.txt")
        all_T_world_cam = self._poses(self.root / "poses" / f"{self.sequence}.txt", count)
        self.speed_source = speed_source
        self.speeds_mps = self._speeds(
            sequence_dir, speed_source, raw_root, all_times_s, all_T_world_cam
        )
        self.times_s = all_times_s[self.frame_numbers]
        self.ground_truth_T_world_cam = (
            None if all_T_world_cam is None else all_T_world_cam[self.frame_numbers]
        )

        first = read_rgb_image(self.image_paths[0])
        self.native_size = first.shape[:2]
        self.height = int(height) if height is not None else self.native_size[0]
        self.width = int(width) if width is not None else self.native_size[1]
        self.fit = ImageFit(tuple(self.native_size), (self.height, self.width), resize_policy)
        projection = self._projection(sequence_dir / "calib.txt")
        K_native = torch.as_tensor(projection[:, :3], dtype=torch.float64)
        self.K = self.fit.intrinsics(K_native).float()
        self.depth_root = None if depth_root is None else Path(depth_root).expanduser()
        self.depth_paths = self._depth_paths(sequence_dir)

    # --- reading the files -------------------------------------------------------------------

    @staticmethod
    def _image_dir(sequence_dir: Path, camera: str) -> Path:
        if camera == "auto":
            for name in CAMERAS:
                if (sequence_dir / name).is_dir():
                    return sequence_dir / name
            raise DatasetFormatError(
                f"{sequence_dir} has neither image_2/ (colour) nor image_0/ (grayscale)"
            )
        if camera not in CAMERAS:
            raise ValueError(f"camera must be auto, {' or '.join(CAMERAS)}; got {camera!r}")
        if not (sequence_dir / camera).is_dir():
            raise DatasetFormatError(f"image folder {sequence_dir / camera} not found")
        return sequence_dir / camera

    def _depth_paths(self, sequence_dir: Path) -> list[Path] | None:
        """The ground-truth depth file of each used frame, or None without depth."""
        if self.depth_root is None:
            depth_dir = sequence_dir / "depth"
            if not depth_dir.is_dir():
                return None
            return [depth_dir / f"{path.stem}.npy" for path in self.image_paths]
        if self.image_dir.name != "image_2":
            raise ValueError(
                f"depth_root needs camera image_2, not {self.image_dir.name}: KITTI's annotated "
                "depth exists for the colour cameras only"
            )
        if self.sequence not in ODOMETRY_RAW_DRIVES:
            raise DatasetFormatError(
                f"depth_root is set, but KITTI odometry sequence {self.sequence!r} has no KITTI "
                f"raw drive and so no annotated depth (only {', '.join(ODOMETRY_RAW_DRIVES)} do)"
            )
        drive = raw_drive(self.sequence)
        paths = [
            kitti_depth_path(self.depth_root, drive, drive.first_frame + int(i))
            for i in self.frame_numbers
        ]
        if not paths[0].parent.is_dir():
            raise DatasetFormatError(
                f"annotated depth folder {paths[0].parent} not found (sequence {self.sequence} "
                f"is {drive.describe()}); depth_root must hold {drive.folder_name}/"
            )
        return paths

    def _projection(self, calib_path: Path) -> np.ndarray:
        matrices = read_calibration(calib_path)
        wanted = CAMERAS[self.image_dir.name]
        if wanted in matrices:
            return matrices[wanted]
        other = "P0" if wanted == "P2" else "P2"
        if other in matrices:
            log.warning(
                "%s has no %s row; using %s for %s", calib_path, wanted, other, self.image_dir.name
            )
            return matrices[other]
        raise DatasetFormatError(f"{calib_path} has no {wanted} (or {other}) row")

    @staticmethod
    def _column(path: Path, count: int, required: bool) -> np.ndarray | None:
        if not path.is_file():
            if required:
                raise DatasetFormatError(f"{path} not found")
            return None
        values = read_number_rows(path, 1)[:, 0]
        if len(values) != count:
            raise DatasetFormatError(
                f"{path} has {len(values)} rows but the sequence has {count} images"
            )
        return values

    @staticmethod
    def _poses(path: Path, count: int) -> np.ndarray | None:
        if not path.is_file():
            return None
        rows = read_number_rows(path, 12)
        if len(rows) != count:
            raise DatasetFormatError(
                f"{path} has {len(rows)} poses but the sequence has {count} images"
            )
        T = np.tile(np.eye(4), (len(rows), 1, 1))
        T[:, :3, :] = rows.reshape(-1, 3, 4)
        return T

    def _speeds(
        self,
        sequence_dir: Path,
        speed_source: str,
        raw_root: str | Path | None,
        all_times_s: np.ndarray,
        all_T_world_cam: np.ndarray | None,
    ) -> np.ndarray:
        """(N,) speed in m/s of the used frames; "poses" differentiates over all frames."""
        if speed_source not in SPEED_SOURCES:
            raise ValueError(
                f"speed_source must be one of {', '.join(SPEED_SOURCES)}; got {speed_source!r}"
            )
        count = len(all_times_s)
        if speed_source == "oxts":
            if raw_root is None:
                raise ValueError(
                    "speed_source='oxts' needs raw_root, the KITTI raw folder holding "
                    f"{raw_drive(self.sequence).date}/"
                )
            return oxts_speeds_mps(raw_root, self.sequence, self.frame_numbers, count)
        if speed_source == "poses":
            if all_T_world_cam is None:
                raise DatasetFormatError(
                    f"speed_source='poses' needs ground truth at "
                    f"{self.root / 'poses' / (self.sequence + '.txt')}, which is missing"
                )
            return speeds_from_poses(all_T_world_cam, all_times_s)[self.frame_numbers]
        path = sequence_dir / "speed.txt"
        if not path.is_file():
            raise DatasetFormatError(
                f"{path} not found. Real KITTI ships no speed file: pass speed_source='poses' to "
                "derive speed from the ground-truth poses and times"
            )
        speeds = self._column(path, count, required=True)
        if (speeds < 0).any():
            line = int(np.flatnonzero(speeds < 0)[0]) + 1
            raise DatasetFormatError(f"{path}, line {line}: speed must not be negative")
        return speeds[self.frame_numbers]

    @property
    def speed_source_description(self) -> str:
        """Where the speeds come from, as metrics.json records it."""
        if self.speed_source == "oxts":
            return f"oxts ({raw_drive(self.sequence).folder_name})"
        return SPEED_DESCRIPTIONS[self.speed_source]

    # --- the dataset -------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.image_paths)

    def __getitem__(self, index: int) -> Frame:
        index = self.position(index)
        image = read_rgb_image(self.image_paths[index], tuple(self.native_size))
        return self.make_frame(index, self.fit.image(image))

    @property
    def has_depth(self) -> bool:
        return self.depth_paths is not None

    def depth_m(self, index: int) -> Tensor | None:
        """(1, H, W) float32 ground-truth z-depth in metres (inf: sky, NaN: no measurement), or
        None without depth or, with depth_root, for a frame KITTI did not annotate."""
        if self.depth_paths is None:
            return None
        path = self.depth_paths[index]
        if self.depth_root is None:
            if not path.is_file():
                raise DatasetFormatError(f"depth file {path} not found")
            depth = np.load(path)
        elif path.is_file():
            depth = read_kitti_depth_png(path)
        else:
            return None  # annotated drives skip their first and last frames
        if depth.ndim != 2 or depth.shape != tuple(self.native_size):
            raise DatasetFormatError(
                f"{path} has shape {depth.shape}, expected the image size {tuple(self.native_size)}"
            )
        return torch.from_numpy(self.fit.image(depth.astype(np.float32), nearest=True))[None]
