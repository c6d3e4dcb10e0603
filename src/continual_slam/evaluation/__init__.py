"""Evaluation: KITTI odometry errors, trajectory files (AQ / RQ and reports build on these)."""
