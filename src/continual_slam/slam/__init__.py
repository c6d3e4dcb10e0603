"""SLAM backends: odometry chaining, and the gtsam pose graph with loop closure and a dense map."""

from continual_slam.slam.base import SceneGroundTruth, SlamBackend
from continual_slam.slam.dense_map import DenseMap
from continual_slam.slam.gtsam_backend import GtsamBackend
from continual_slam.slam.loop_detector import LoopDetector, LoopNet
from continual_slam.slam.loop_verification import PhotometricVerifier
from continual_slam.slam.odometry import OdometryBackend
from continual_slam.slam.pose_graph import PoseGraph

__all__ = [
    "DenseMap",
    "GtsamBackend",
    "LoopDetector",
    "LoopNet",
    "OdometryBackend",
    "PhotometricVerifier",
    "PoseGraph",
    "SceneGroundTruth",
    "SlamBackend",
]
