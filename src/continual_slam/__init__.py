"""Continual SLAM: online self-supervised visual odometry that adapts and remembers."""

__version__ = "0.1.0"
