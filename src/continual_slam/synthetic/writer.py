"""Writing a synthetic scene in the KITTI odometry layout, and reusing it when already written.

``ROOT/sequences/XX/`` gets image_2/NNNNNN.png, depth/NNNNNN.npy (float32 z-depth in metres,
inf where the pixel sees sky), calib.txt (a P2 row for the written image size), times.txt,
speed.txt and a manifest; ``ROOT/poses/XX.txt`` the camera-to-world poses (3x4 rows). The
manifest records a hash of everything the scene is generated from; a later request with the
same hash reuses the files. A sequence folder is filled under a temporary name and renamed when
complete, under a lock, so an interrupted or concurrent run never leaves a half scene in place.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from continual_slam.errors import UserError
from continual_slam.synthetic.environments import EnvironmentSpec
from continual_slam.synthetic.scene import SyntheticScene

MANIFEST_NAME = "synthetic_scene.json"
# Bump when the generator's output changes for the same parameters: caches then regenerate.
GENERATOR_VERSION = 1


class OutputFolderError(UserError, OSError):
    """The output folder cannot be created or written."""


def scene_parameters(
    env: EnvironmentSpec, scene_index: int, num_frames: int, height: int, width: int
) -> dict[str, Any]:
    """Everything a scene's files depend on (its cache key)."""
    return {
        "generator_version": GENERATOR_VERSION,
        "environment": env.to_dict(),
        "scene_index": int(scene_index),
        "num_frames": int(num_frames),
        "height": int(height),
        "width": int(width),
    }


def parameters_digest(parameters: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(parameters, sort_keys=True).encode()).hexdigest()[:16]


def ensure_writable(folder: Path) -> None:
    """Create ``folder`` if needed and check that files can be written into it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        raise OutputFolderError(
            f"cannot write into output folder {folder}: {error.strerror or error}"
        ) from error


def _line_count(path: Path) -> int:
    return sum(1 for line in path.read_text().splitlines() if line.strip())


def is_complete(root: Path, sequence: str, digest: str, num_frames: int) -> bool:
    """True when ROOT holds the whole scene generated from parameters with this digest."""
    sequence_dir = root / "sequences" / sequence
    manifest, poses = sequence_dir / MANIFEST_NAME, root / "poses" / f"{sequence}.txt"
    if not (manifest.is_file() and poses.is_file()):
        return False
    try:
        recorded = json.loads(manifest.read_text()).get("digest")
    except (json.JSONDecodeError, AttributeError):
        return False
    return (
        recorded == digest
        and len(list((sequence_dir / "image_2").glob("*.png"))) == num_frames
        and len(list((sequence_dir / "depth").glob("*.npy"))) == num_frames
        and _line_count(sequence_dir / "times.txt") == num_frames
        and _line_count(poses) == num_frames
    )


@contextmanager
def _locked(path: Path):
    with open(path, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _projection_row(K: np.ndarray) -> str:
    P = np.hstack([K, np.zeros((3, 1))])
    return "P2: " + " ".join(f"{value:.12e}" for value in P.ravel())


def _write_sequence(scene: SyntheticScene, folder: Path, progress) -> None:
    (folder / "image_2").mkdir(parents=True)
    (folder / "depth").mkdir()
    for index in range(len(scene)):
        frame = scene.render(index)
        bgr = cv2.cvtColor(np.round(frame.rgb * 255).astype(np.uint8), cv2.COLOR_RGB2BGR)
        if not cv2.imwrite(str(folder / "image_2" / f"{index:06d}.png"), bgr):
            raise OutputFolderError(f"cannot write images into {folder / 'image_2'}")
        np.save(folder / "depth" / f"{index:06d}.npy", frame.depth_m.astype(np.float32))
        if progress is not None:
            progress(index + 1, len(scene))
    (folder / "calib.txt").write_text(_projection_row(scene.K) + "\n")
    (folder / "times.txt").write_text("".join(f"{t:.6e}\n" for t in scene.times_s))
    (folder / "speed.txt").write_text("".join(f"{v:.6f}\n" for v in scene.speeds_mps))


def write_kitti_scene(
    scene: SyntheticScene,
    root: str | Path,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Path, bool]:
    """Write the scene as sequence XX (its two-digit index) under ``root``.

    Returns the sequence folder and whether it was written (False: an identical scene was
    already there). A sequence folder not written by this generator is only replaced with
    ``overwrite``; one written for other parameters is regenerated.
    """
    root = Path(root).expanduser()
    ensure_writable(root)
    sequence = f"{scene.scene_index:02d}"
    sequences_dir, poses_dir = root / "sequences", root / "poses"
    sequence_dir, pose_file = sequences_dir / sequence, poses_dir / f"{sequence}.txt"
    parameters = scene_parameters(
        scene.env, scene.scene_index, scene.num_frames, scene.height, scene.width
    )
    digest = parameters_digest(parameters)
    ensure_writable(sequences_dir)
    ensure_writable(poses_dir)
    with _locked(sequences_dir / f".{sequence}.lock"):
        if is_complete(root, sequence, digest, scene.num_frames):
            return sequence_dir, False
        ours = (sequence_dir / MANIFEST_NAME).is_file()
        if (sequence_dir.exists() or pose_file.exists()) and not ours and not overwrite:
            raise FileExistsError(
                f"{sequence_dir} or {pose_file} exists and was not written by the synthetic "
                "generator; choose another output folder or scene, or overwrite it explicitly"
            )
        started = time.perf_counter()
        manifest = {
            "digest": digest,
            "parameters": parameters,
            "environment": scene.env.name,
            "scene_name": scene.name,
            "is_loop": scene.is_loop,
            "first_revisit_frame": scene.first_revisit_frame,
            "stops": [
                {"start_s": start, "duration_s": length} for start, length in scene.trajectory.stops
            ],
            "distance_m": float(scene.trajectory.distance_m[-1]),
            "depth": "float32 z-depth in metres along the optical axis; inf where sky",
        }
        partial = sequences_dir / f".{sequence}.partial-{os.getpid()}"
        shutil.rmtree(partial, ignore_errors=True)
        try:
            _write_sequence(scene, partial, progress)
            manifest["render_seconds"] = round(time.perf_counter() - started, 3)
            (partial / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2) + "\n")
            if sequence_dir.exists():
                shutil.rmtree(sequence_dir)
            partial.rename(sequence_dir)
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        rows = scene.T_world_cam[:, :3, :].reshape(len(scene), 12)
        poses_tmp = poses_dir / f".{sequence}.txt.partial-{os.getpid()}"
        poses_tmp.write_text("".join(" ".join(f"{v:.9e}" for v in row) + "\n" for row in rows))
        os.replace(poses_tmp, pose_file)
    return sequence_dir, True
