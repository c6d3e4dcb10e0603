"""Cityscapes video snippets as scenes, for pre-training (the paper pre-trains on Cityscapes).

The official layout, read in place and never written to::

    ROOT/leftImg8bit_sequence/SPLIT/CITY/CITY_SEQ_FRAME_leftImg8bit.png  RGB, 2048x1024
    ROOT/vehicle_sequence/SPLIT/CITY/CITY_SEQ_FRAME_vehicle.json    {"speed": m/s, "yawRate", ...}
    ROOT/timestamp_sequence/SPLIT/CITY/CITY_SEQ_FRAME_timestamp.txt one integer, nanoseconds
    ROOT/camera/SPLIT/CITY/CITY_SEQ_FRAME_camera.json  {"intrinsic": {"fx", "fy", "u0", "v0"}}

SEQ and FRAME are six digits. A snippet is a run of consecutive FRAME numbers of one SEQ (the
release cuts 30 frames around each annotated frame, the 20th; one SEQ may hold several snippets
with gaps between them). Each snippet is its own scene, so no triplet spans a gap. The camera
package often ships a file for the annotated frame only, so a snippet takes its intrinsics from
whichever of its frames has one.

The bottom of every Cityscapes frame shows the ego vehicle's bonnet, which moves with the camera
and so contradicts the photometric loss's static-scene assumption; `crop_bottom_fraction` cuts
it off (0.25, as SfMLearner and ManyDepth do on Cityscapes: 1024 -> 768 rows). Cutting rows at
the bottom leaves fx, fy, u0 and v0 unchanged; `ImageFit` then maps the cut frame to the
configured size with exact intrinsics. The authors' code resizes the uncut frame
(crop_bottom_fraction=0).
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from continual_slam.data.files import DatasetFormatError, read_rgb_image
from continual_slam.data.masks import box_file_to_valid_mask
from continual_slam.data.resize import ImageFit
from continual_slam.data.scene import SceneDataset
from continual_slam.data.types import Frame
from continual_slam.registry import DATASETS

IMAGE_FOLDER = "leftImg8bit_sequence"
VEHICLE_FOLDER = "vehicle_sequence"
TIMESTAMP_FOLDER = "timestamp_sequence"
CAMERA_FOLDER = "camera"
IMAGE_SUFFIX = "_leftImg8bit.png"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# --- names and folders ---------------------------------------------------------------------------


def parse_image_name(name: str, city: str) -> tuple[str, int] | None:
    """(SEQ, FRAME number) of "CITY_SEQ_FRAME_leftImg8bit.png", None for any other name."""
    if not (name.startswith(f"{city}_") and name.endswith(IMAGE_SUFFIX)):
        return None
    words = name[len(city) + 1 : -len(IMAGE_SUFFIX)].split("_")
    if len(words) != 2 or not all(len(w) == 6 and w.isdigit() for w in words):
        return None
    return words[0], int(words[1])


def consecutive_runs(frame_numbers: Sequence[int]) -> list[list[int]]:
    """Sorted frame numbers split where they stop being consecutive."""
    runs: list[list[int]] = []
    for number in sorted(frame_numbers):
        if runs and number == runs[-1][-1] + 1:
            runs[-1].append(number)
        else:
            runs.append([number])
    return runs


def list_snippets(image_dir: Path, city: str) -> list[tuple[str, list[int]]]:
    """(SEQ, frame numbers) of every snippet in one city's image folder, by SEQ then frame."""
    frames_by_sequence: dict[str, list[int]] = {}
    with os.scandir(image_dir) as entries:
        for entry in entries:
            parsed = parse_image_name(entry.name, city)
            if parsed is not None:
                frames_by_sequence.setdefault(parsed[0], []).append(parsed[1])
    return [
        (sequence, run)
        for sequence in sorted(frames_by_sequence)
        for run in consecutive_runs(frames_by_sequence[sequence])
    ]


def existing_dir(path: Path, what: str) -> Path:
    """`path` if it is a folder; otherwise an error naming it and what its parent holds."""
    if path.is_dir():
        return path
    parent = path.parent
    present = sorted(p.name for p in parent.iterdir() if p.is_dir()) if parent.is_dir() else []
    hint = f"; {parent} holds {', '.join(present)}" if present else ""
    raise DatasetFormatError(f"{what} folder {path} not found{hint}")


def split_dir(root: Path, folder: str, split: str) -> Path:
    """ROOT/folder/split, checked level by level so the error names the missing one."""
    existing_dir(root / folder, f"Cityscapes {folder}")
    return existing_dir(root / folder / split, f"{folder} split")


def city_dir(root: Path, folder: str, split: str, city: str) -> Path:
    """ROOT/folder/split/city, checked level by level so the error names the missing one."""
    return existing_dir(split_dir(root, folder, split) / city, f"{folder} city")


# --- per-frame files -----------------------------------------------------------------------------


def read_json(path: Path) -> dict:
    """The JSON object of `path`; errors name the file and, for bad syntax, the line."""
    if not path.is_file():
        raise DatasetFormatError(f"{path} not found")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise DatasetFormatError(
            f"{path}, line {error.lineno}: malformed JSON ({error.msg})"
        ) from None
    if not isinstance(data, dict):
        raise DatasetFormatError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def json_number(data: dict, keys: Sequence[str], path: Path) -> float:
    """The finite number at data[keys[0]][keys[1]]...; errors name the file and the key."""
    value = data
    for depth, key in enumerate(keys):
        if not isinstance(value, dict) or key not in value:
            raise DatasetFormatError(f"{path}: no {'.'.join(keys[: depth + 1])!r} entry")
        value = value[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DatasetFormatError(f"{path}: {'.'.join(keys)!r} must be a finite number: {value!r}")
    return float(value)


def read_speed_mps(path: Path) -> float:
    """Vehicle speed in m/s of a vehicle_sequence JSON (its "speed" entry)."""
    speed_mps = json_number(read_json(path), ["speed"], path)
    if speed_mps < 0:
        raise DatasetFormatError(f"{path}: speed must not be negative, got {speed_mps}")
    return speed_mps


def read_timestamp_ns(path: Path) -> int:
    """The non-negative integer nanoseconds of a timestamp_sequence file."""
    if not path.is_file():
        raise DatasetFormatError(f"{path} not found")
    words = path.read_text().split()
    if len(words) != 1 or not (words[0].isascii() and words[0].isdigit()):
        raise DatasetFormatError(f"{path}, line 1: expected one integer (nanoseconds)")
    return int(words[0])


def read_intrinsics(path: Path) -> np.ndarray:
    """(3, 3) float64 intrinsics of a camera JSON (intrinsic fx, fy, u0, v0), native pixels."""
    data = read_json(path)
    fx, fy, u0, v0 = (
        json_number(data, ["intrinsic", key], path) for key in ("fx", "fy", "u0", "v0")
    )
    if fx <= 0 or fy <= 0:
        raise DatasetFormatError(f"{path}: focal lengths must be positive, got fx={fx}, fy={fy}")
    return np.array([[fx, 0.0, u0], [0.0, fy, v0], [0.0, 0.0, 1.0]])


def check_timestamps_increase(timestamps_ns: Sequence[int], paths: Sequence[Path]) -> None:
    """Raise naming the first timestamp file that is not later than the one before."""
    for previous, current, path in zip(timestamps_ns, timestamps_ns[1:], paths[1:], strict=False):
        if current <= previous:
            raise DatasetFormatError(
                f"{path}: timestamp {current} ns is not after the previous frame's {previous} ns"
            )


def read_png_size(path: Path) -> tuple[int, int] | None:
    """(height, width) from a PNG's header without decoding it; None if it is no PNG."""
    with path.open("rb") as file:
        header = file.read(24)
    if len(header) < 24 or header[:8] != PNG_SIGNATURE or header[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", header[16:24])
    return height, width


# --- one snippet ---------------------------------------------------------------------------------


@DATASETS.register("cityscapes")
class CityscapesSnippet(SceneDataset):
    """One Cityscapes snippet; items are Frames in frame order.

    root: the folder holding leftImg8bit_sequence/, vehicle_sequence/, timestamp_sequence/ and
    camera/; split: "train", "val" or "test"; city: e.g. "aachen"; sequence: SEQ ("000000"; ints
    are zero-padded); frame: any FRAME number of the snippet (e.g. the annotated one, as gtFine
    names it), None when SEQ holds a single snippet; height / width: output size (None: the
    native size after the bonnet cut); resize_policy: "resize" or "crop" (`ImageFit`);
    crop_bottom_fraction: share of native rows cut at the bottom (the bonnet) before fitting;
    boxes_dir: optional folder of dynamic-object box files named after the image,
    CITY_SEQ_FRAME_leftImg8bit.txt (`continual_slam.data.masks`), in pixels of the full native
    frame (or of a scaled copy that a "# size W H" line names); environment: the domain label.

    Attributes: frame_numbers (N,); timestamps_ns (N,) int64 as recorded; times_s (N,) seconds
    since the snippet's first frame; speeds_mps (N,); K (3, 3) float32 at height x width;
    ground_truth_T_world_cam None (Cityscapes has no poses); environment, scene_name.
    """

    speed_source_description = "vehicle"
    ground_truth_T_world_cam = None

    def __init__(
        self,
        root: str | Path,
        split: str,
        city: str,
        sequence: str | int,
        frame: int | None = None,
        height: int | None = None,
        width: int | None = None,
        resize_policy: str = "resize",
        crop_bottom_fraction: float = 0.25,
        boxes_dir: str | Path | None = None,
        environment: str = "cityscapes",
    ) -> None:
        if not 0.0 <= crop_bottom_fraction < 1.0:
            raise ValueError(f"crop_bottom_fraction must be in [0, 1), got {crop_bottom_fraction}")
        self.root = Path(root).expanduser()
        self.split, self.city = str(split), str(city)
        self.sequence = f"{sequence:06d}" if isinstance(sequence, int) else str(sequence)
        self.environment = environment
        image_dir = city_dir(self.root, IMAGE_FOLDER, self.split, self.city)
        self.frame_numbers = self._snippet_frames(image_dir, frame)
        self.scene_name = f"{environment}_{self.stem(self.frame_numbers[0])}"
        self.image_paths = [image_dir / f"{self.stem(n)}{IMAGE_SUFFIX}" for n in self.frame_numbers]

        vehicle_dir = city_dir(self.root, VEHICLE_FOLDER, self.split, self.city)
        self.speeds_mps = np.array(
            [
                read_speed_mps(vehicle_dir / f"{self.stem(n)}_vehicle.json")
                for n in self.frame_numbers
            ]
        )
        timestamp_dir = city_dir(self.root, TIMESTAMP_FOLDER, self.split, self.city)
        timestamp_paths = [
            timestamp_dir / f"{self.stem(n)}_timestamp.txt" for n in self.frame_numbers
        ]
        timestamps_ns = [read_timestamp_ns(path) for path in timestamp_paths]
        check_timestamps_increase(timestamps_ns, timestamp_paths)
        self.timestamps_ns = np.array(timestamps_ns, np.int64)
        self.times_s = (self.timestamps_ns - self.timestamps_ns[0]) / 1e9  # exact int difference

        self.camera_path = self._camera_path()
        self.native_size = self._native_size()
        self.kept_rows = round(self.native_size[0] * (1.0 - crop_bottom_fraction))
        self.crop_bottom_fraction = crop_bottom_fraction
        self.height = int(height) if height is not None else self.kept_rows
        self.width = int(width) if width is not None else self.native_size[1]
        self.fit = ImageFit(
            (self.kept_rows, self.native_size[1]), (self.height, self.width), resize_policy
        )
        # cutting rows at the bottom moves neither the origin nor the principal point
        K_native = torch.as_tensor(read_intrinsics(self.camera_path))
        self.K = self.fit.intrinsics(K_native).float()
        self.boxes_dir = None if boxes_dir is None else Path(boxes_dir).expanduser()

    def stem(self, frame_number: int) -> str:
        """CITY_SEQ_FRAME, the part all of a frame's files share."""
        return f"{self.city}_{self.sequence}_{frame_number:06d}"

    # --- reading the files -----------------------------------------------------------------------

    def _snippet_frames(self, image_dir: Path, frame: int | None) -> list[int]:
        runs = [
            run
            for sequence, run in list_snippets(image_dir, self.city)
            if sequence == self.sequence
        ]
        if not runs:
            raise DatasetFormatError(
                f"no images {self.city}_{self.sequence}_FRAME{IMAGE_SUFFIX} in {image_dir}"
            )
        spans = ", ".join(f"{run[0]}-{run[-1]}" for run in runs)
        if frame is None:
            if len(runs) > 1:
                raise ValueError(
                    f"{self.city}_{self.sequence} holds {len(runs)} snippets (frames {spans}); "
                    "pass frame= to choose one"
                )
            return runs[0]
        for run in runs:
            if run[0] <= int(frame) <= run[-1]:
                return run
        raise DatasetFormatError(
            f"no snippet of {self.city}_{self.sequence} in {image_dir} holds frame {frame} "
            f"(frames {spans})"
        )

    def _camera_path(self) -> Path:
        camera_dir = self.root / CAMERA_FOLDER / self.split / self.city
        for number in self.frame_numbers:
            path = camera_dir / f"{self.stem(number)}_camera.json"
            if path.is_file():
                return path
        first, last = self.stem(self.frame_numbers[0]), self.stem(self.frame_numbers[-1])
        raise DatasetFormatError(
            f"no camera file for the snippet {first} .. {last}: none of "
            f"{camera_dir}/{self.city}_{self.sequence}_FRAME_camera.json exists for its frames"
        )

    def _native_size(self) -> tuple[int, int]:
        """(height, width) of the first image whose PNG header reads (a bad one fails later)."""
        for path in self.image_paths:
            if path.is_file() and (size := read_png_size(path)) is not None:
                return size
        raise DatasetFormatError(
            f"no image of the snippet {self.image_paths[0]} .. {self.image_paths[-1].name} "
            "has a readable PNG header"
        )

    def _valid_mask(self, image_path: Path) -> Tensor | None:
        """(1, H, W) mask at the output size: 0 on any pixel that a box touches."""
        if self.boxes_dir is None:
            return None
        box_path = self.boxes_dir / f"{image_path.name[: -len('.png')]}.txt"
        native = box_file_to_valid_mask(box_path, *self.native_size)[0].numpy()
        # area-averaging, then keeping only fully valid pixels, masks every touched pixel
        fitted = self.fit.image(np.ascontiguousarray(native[: self.kept_rows]))
        return torch.from_numpy(fitted > 0.999).float()[None]

    # --- the dataset -----------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.frame_numbers)

    def __getitem__(self, index: int) -> Frame:
        index = self.position(index)
        path = self.image_paths[index]
        image = read_rgb_image(path, tuple(self.native_size))
        return self.make_frame(
            index, self.fit.image(image[: self.kept_rows]), self._valid_mask(path)
        )


# --- many snippets -------------------------------------------------------------------------------


def evenly_spread(count: int, wanted: int | None) -> list[int]:
    """`wanted` indices spread evenly over range(count), always including 0 (all when None)."""
    if wanted is None or wanted >= count:
        return list(range(count))
    if wanted < 1:
        raise ValueError(f"max_snippets must be at least 1 or null, got {wanted}")
    return [i * count // wanted for i in range(wanted)]


@DATASETS.register("cityscapes_sequences")
class CityscapesSequences:
    """Many Cityscapes snippets of one split, each its own scene (for `stream.pretraining_scenes`).

    Not a scene itself: the pre-training stage expands it into `snippets`. cities: names, or
    None for every city folder of the split; max_snippets: at most this many, spread evenly over
    the snippets in (city, SEQ, frame) order, deterministically (None: all). The other arguments
    are those of `CityscapesSnippet`, shared by every snippet.
    """

    def __init__(
        self,
        root: str | Path,
        split: str = "train",
        cities: Sequence[str] | str | None = None,
        max_snippets: int | None = None,
        height: int | None = None,
        width: int | None = None,
        resize_policy: str = "resize",
        crop_bottom_fraction: float = 0.25,
        boxes_dir: str | Path | None = None,
        environment: str = "cityscapes",
    ) -> None:
        self.root = Path(root).expanduser()
        self.split = str(split)
        self.environment = environment
        image_split_dir = split_dir(self.root, IMAGE_FOLDER, self.split)
        if cities is None:
            cities = sorted(p.name for p in image_split_dir.iterdir() if p.is_dir())
        elif isinstance(cities, str):
            cities = [cities]
        self.cities = [str(city) for city in cities]
        found = [
            (city, sequence, run[0])
            for city in self.cities
            for sequence, run in list_snippets(
                city_dir(self.root, IMAGE_FOLDER, self.split, city), city
            )
        ]
        if not found:
            raise DatasetFormatError(f"no snippets in {image_split_dir} for cities {self.cities}")
        self.snippets = [
            CityscapesSnippet(
                self.root,
                self.split,
                city,
                sequence,
                frame=first_frame,
                height=height,
                width=width,
                resize_policy=resize_policy,
                crop_bottom_fraction=crop_bottom_fraction,
                boxes_dir=boxes_dir,
                environment=environment,
            )
            for city, sequence, first_frame in (
                found[i] for i in evenly_spread(len(found), max_snippets)
            )
        ]
