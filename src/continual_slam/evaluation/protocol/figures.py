"""The protocol's figures: paper Fig. 5 (trajectories on k2 after k1 and r1) and Fig. 6
(translation error over the first frames of k2), one curve per strategy."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_retention_trajectories(
    path: Path,
    pred_T_world_cam: Mapping[str, np.ndarray],
    gt_T_world_cam: np.ndarray | None,
    title: str,
) -> None:
    """Bird's-eye view (x right, z forward) of each strategy's (N, 4, 4) estimate and the ground
    truth, all starting at the identity; the hexagon marks the start. Saved as PNG."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(6, 6))
    if gt_T_world_cam is not None:
        axes.plot(gt_T_world_cam[:, 0, 3], gt_T_world_cam[:, 2, 3], "k--", label="ground truth")
    for i, (strategy, poses) in enumerate(pred_T_world_cam.items()):
        axes.plot(poses[:, 0, 3], poses[:, 2, 3], color=f"C{i}", label=strategy)
    axes.plot([0.0], [0.0], "kh", markersize=10, label="start")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("z [m]")
    axes.set_title(title)
    axes.axis("equal")
    axes.legend(loc="best")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_retention_errors(
    path: Path, errors: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str
) -> None:
    """Per strategy (frame index (M,), relative translation error (M,) in %) as lines."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 4))
    for i, (strategy, (frames, error_percent)) in enumerate(errors.items()):
        axes.plot(frames, error_percent, color=f"C{i}", label=strategy)
    axes.set_xlabel("frame")
    axes.set_ylabel("relative translation error [%]")
    axes.set_title(title)
    axes.legend(loc="best")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
