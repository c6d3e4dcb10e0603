"""Continual-learning strategies: what each online step updates and what persists."""

from continual_slam.strategies.base import ContinualStrategy, SceneInfo
from continual_slam.strategies.dual import DualNetworkStrategy
from continual_slam.strategies.offline import OfflineStrategy
from continual_slam.strategies.single_network import ExpertStrategy, FixedStrategy, GeneralStrategy

__all__ = [
    "ContinualStrategy",
    "DualNetworkStrategy",
    "ExpertStrategy",
    "FixedStrategy",
    "GeneralStrategy",
    "OfflineStrategy",
    "SceneInfo",
]
