"""Learning without forgetting for continual_slam, as a third-party strategy plugin."""

from continual_slam_lwf.strategy import LwfStrategy

__all__ = ["LwfStrategy"]
