"""Evaluation: KITTI odometry errors, alignment, ATE / RPE (evo), AQ / RQ, trajectory files."""
