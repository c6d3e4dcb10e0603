"""The procedural multi-environment world: street cities ray-cast with exact depth and poses.

`environments` defines the domains, `scene` one drive with its ground truth, `writer` the KITTI
odometry layout on disk, `dataset` the cached, registered dataset (`dataset=synthetic`).
"""

from continual_slam.synthetic.environments import (
    EnvironmentSpec,
    get_environment,
    list_environments,
    resolve_environment,
)
from continual_slam.synthetic.scene import SyntheticScene
from continual_slam.synthetic.writer import write_kitti_scene

__all__ = [
    "EnvironmentSpec",
    "SyntheticScene",
    "get_environment",
    "list_environments",
    "resolve_environment",
    "write_kitti_scene",
]
