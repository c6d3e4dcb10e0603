"""SLAM backends: odometry chaining (and, later, loop closure with a pose graph)."""

from continual_slam.slam.base import SlamBackend
from continual_slam.slam.odometry import OdometryBackend

__all__ = ["OdometryBackend", "SlamBackend"]
