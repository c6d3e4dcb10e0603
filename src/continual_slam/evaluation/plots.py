"""Pictures of trajectories for people."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_trajectory_top_down(
    path: Path, pred_T_world_cam: np.ndarray, gt_T_world_cam: np.ndarray | None, title: str
) -> None:
    """Bird's-eye view (x right, z forward in the KITTI camera convention) saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 6))
    if gt_T_world_cam is not None:
        axes.plot(gt_T_world_cam[:, 0, 3], gt_T_world_cam[:, 2, 3], "k--", label="ground truth")
    axes.plot(pred_T_world_cam[:, 0, 3], pred_T_world_cam[:, 2, 3], "C0-", label="estimate")
    axes.plot(pred_T_world_cam[:1, 0, 3], pred_T_world_cam[:1, 2, 3], "go", label="start")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("z [m]")
    axes.set_title(title)
    axes.axis("equal")
    axes.legend(loc="best")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
