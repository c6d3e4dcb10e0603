"""The protocol's figures from protocol.json's numbers: paper Fig. 5 (trajectories on k2 after
k1 and r1) and Fig. 6 (translation error over the first frames of k2).

Replicates deploy on different scene instances (other routes), so Fig. 5 draws one panel per
replicate; Fig. 6 draws every replicate as a thin line and, where they share frame indices,
their mean as a thick one, one colour per strategy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from continual_slam.evaluation.protocol.result import ProtocolResult

FIGURES = ("retention_trajectory", "retention_error")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_retention_trajectories(
    path: Path,
    panels: Sequence[Mapping],
    strategies: Sequence[str],
    title: str,
) -> None:
    """Bird's-eye view (x right, z forward), one panel per replicate: each strategy's estimate
    and the ground truth, all starting at the identity; the hexagon marks the start.

    panels: per replicate {"label", "ground_truth_xz": [xs, zs] or None, "trajectory_xz":
    {strategy: [xs, zs]}}. Saved as PNG."""
    plt = _pyplot()
    count = max(len(panels), 1)
    figure, axes = plt.subplots(1, count, figsize=(5 * count, 5), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=False):
        gt = panel.get("ground_truth_xz")
        if gt is not None:
            ax.plot(gt[0], gt[1], "k--", label="ground truth")
        for i, strategy in enumerate(strategies):
            xz = panel["trajectory_xz"].get(strategy)
            if xz is not None:
                ax.plot(xz[0], xz[1], color=f"C{i}", label=strategy)
        ax.plot([0.0], [0.0], "kh", markersize=10, label="start")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title(panel["label"])
        ax.axis("equal")
    axes[0][0].legend(loc="best")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_retention_errors(
    path: Path,
    errors: Mapping[str, Sequence[tuple[Sequence[int], Sequence[float]]]],
    title: str,
) -> None:
    """Per strategy a list of (frame indices (M,), relative translation error (M,) in %), one
    per replicate: thin lines, and the mean over replicates on their common frames thick."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 4))
    for i, (strategy, curves) in enumerate(errors.items()):
        many = len(curves) > 1
        for j, (frames, error_percent) in enumerate(curves):
            label = None if many or j else strategy
            axes.plot(
                frames,
                error_percent,
                color=f"C{i}",
                label=label,
                linewidth=0.8 if many else 1.5,
                alpha=0.45 if many else 1.0,
            )
        if many:
            common = sorted(set.intersection(*(set(int(f) for f in c[0]) for c in curves)))
            if common:
                stacked = [
                    [dict(zip(map(int, c[0]), c[1], strict=True))[f] for f in common]
                    for c in curves
                ]
                axes.plot(
                    common,
                    np.mean(stacked, axis=0),
                    color=f"C{i}",
                    linewidth=2.0,
                    label=f"{strategy} (mean of {len(curves)})",
                )
            else:
                axes.plot([], [], color=f"C{i}", label=strategy)
    axes.set_xlabel("frame")
    axes.set_ylabel("relative translation error [%]")
    axes.set_title(title)
    axes.legend(loc="best")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def draw_figures(result: ProtocolResult, folder: Path) -> list[Path]:
    """Fig. 5 and 6 of a protocol run into folder/retention_{trajectory,error}.png."""
    strategies = list(result.strategies)
    replicates = result.replicates
    stream = replicates[0].figures["stream"]
    title = f"{stream[-1]} after {' -> '.join(stream[:-1])}"
    panels = []
    for rep in replicates:
        scene = rep.scenes.get(stream[-1], {})
        label = f"replicate {rep.replicate}: {scene.get('scene_name', stream[-1])}"
        panels.append({**rep.figures, "label": label})
    paths = [folder / f"{name}.png" for name in FIGURES]
    plot_retention_trajectories(paths[0], panels, strategies, title)
    errors = {
        s: [
            (c["frames"], c["error_percent"])
            for rep in replicates
            if (c := rep.figures["relative_step_error_percent"].get(s)) is not None
        ]
        for s in strategies
    }
    plot_retention_errors(paths[1], errors, title)
    return paths
