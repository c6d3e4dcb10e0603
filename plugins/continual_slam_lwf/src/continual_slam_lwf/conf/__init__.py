"""Hydra config groups of the plugin, on the search path as pkg://continual_slam_lwf.conf."""
