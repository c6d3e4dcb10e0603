"""The synthetic world as a dataset: a scene is rendered once into a cache, then read like KITTI.

Cache folder: ``cache_dir`` when given, else ``$XDG_CACHE_HOME/continual_slam/synthetic``
(``~/.cache/...`` without XDG_CACHE_HOME). Each scene request gets its own KITTI root there,
named by its parameters and their hash, so differently sized or longer versions of a scene live
side by side and a repeated request reuses the files.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from continual_slam.data.kitti_odometry import KittiOdometrySequence
from continual_slam.registry import DATASETS
from continual_slam.synthetic.environments import EnvironmentSpec, resolve_environment
from continual_slam.synthetic.scene import SyntheticScene
from continual_slam.synthetic.writer import (
    MANIFEST_NAME,
    is_complete,
    parameters_digest,
    scene_parameters,
    write_kitti_scene,
)

log = logging.getLogger(__name__)


def default_cache_dir() -> Path:
    """Where rendered scenes are kept when no cache folder is configured."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "continual_slam" / "synthetic"


def ensure_scene(
    environment: str | Mapping[str, Any] | EnvironmentSpec,
    scene: int,
    num_frames: int,
    height: int | None = None,
    width: int | None = None,
    cache_dir: str | Path | None = None,
) -> Path:
    """Render the scene into the cache unless it is there already; returns its KITTI root."""
    env = resolve_environment(environment)
    height = int(height) if height is not None else env.image_height
    width = int(width) if width is not None else env.image_width
    digest = parameters_digest(scene_parameters(env, scene, num_frames, height, width))
    base = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    root = base / env.name / f"scene{scene:02d}_{num_frames}f_{height}x{width}_{digest[:10]}"
    if not is_complete(root, f"{scene:02d}", digest, num_frames):
        started = time.perf_counter()
        write_kitti_scene(SyntheticScene(env, scene, num_frames, height, width), root)
        log.info(
            "rendered %s scene %d (%d frames) into %s in %.1f s",
            env.name,
            scene,
            num_frames,
            root,
            time.perf_counter() - started,
        )
    return root


@DATASETS.register("synthetic")
class SyntheticSceneDataset(KittiOdometrySequence):
    """Scene ``scene`` of a synthetic environment (procedural city with exact ground truth).

    environment: a built-in name (``cslam list environments``), an environment YAML path or a
    mapping of fields (see ``continual_slam.synthetic.environments``); height / width: image
    size (None: the environment's camera); cache_dir: None for the user cache.
    Frames, intrinsics, speeds, ground truth and depth read as for KITTI; ``environment`` is
    the environment's name, ``scene_name`` ``<environment>_<scene:02d>``; ``manifest`` holds
    the generation record (loop revisit frame, stops, distance).
    """

    def __init__(
        self,
        environment: str | Mapping[str, Any] | EnvironmentSpec = "kitti_like",
        scene: int = 0,
        num_frames: int = 200,
        height: int | None = None,
        width: int | None = None,
        cache_dir: str | Path | None = None,
    ) -> None:
        env = resolve_environment(environment)
        root = ensure_scene(env, scene, num_frames, height, width, cache_dir)
        super().__init__(
            root=root, sequence=f"{scene:02d}", speed_source="file", environment=env.name
        )
        self.scene_index = int(scene)
        manifest_path = root / "sequences" / f"{scene:02d}" / MANIFEST_NAME
        self.manifest: dict[str, Any] = json.loads(manifest_path.read_text())
