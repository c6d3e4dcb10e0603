"""Depth forgetting: the continual-learning accuracy matrix of a stream and its transfers.

Row 0 scores the networks before the first scene (after pre-training), row i after scene i;
column j is environment j's held-out frames (never trained on). From a matrix R of one depth
error, with rows trained on environments `row_environments` (row 0: the pre-training ones),
the transfers of Lopez-Paz & Ranzato (GEM, NeurIPS 2017), with environments as tasks:

    BWT = mean_j (R[T, j] - R[L_j, j])       over environments last trained at a row L_j < T
    FWT = mean_j (R[F_j - 1, j] - R[0, j])   over environments first deployed at a row F_j >= 2

T is the last row; the start row stands in for GEM's random-initialisation baseline b_j, so FWT
asks whether the scenes before F_j changed environment j's depth before it was deployed in.
For an accuracy (delta < 1.25) a negative BWT is forgetting; for an error (abs rel) a positive
one is.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def backward_transfer(
    matrix: np.ndarray, environments: Sequence[str], row_environments: Sequence[Sequence[str]]
) -> float | None:
    """GEM's BWT of `matrix` (rows, environments; NaN where unscored); None without an
    environment trained before the last row."""
    matrix = _checked(matrix, environments, row_environments)
    last = len(matrix) - 1
    changes = []
    for column, environment in enumerate(environments):
        rows = [r for r, trained in enumerate(row_environments) if environment in trained]
        if rows and rows[-1] < last:
            changes.append(matrix[last, column] - matrix[rows[-1], column])
    return _mean(changes)


def forward_transfer(
    matrix: np.ndarray, environments: Sequence[str], row_environments: Sequence[Sequence[str]]
) -> float | None:
    """GEM's FWT of `matrix` against its start row; None without an environment first
    deployed at row 2 or later."""
    matrix = _checked(matrix, environments, row_environments)
    changes = []
    for column, environment in enumerate(environments):
        rows = [r for r, trained in enumerate(row_environments) if environment in trained]
        if rows and rows[0] >= 2:
            changes.append(matrix[rows[0] - 1, column] - matrix[0, column])
    return _mean(changes)


def _checked(
    matrix: np.ndarray, environments: Sequence[str], row_environments: Sequence[Sequence[str]]
) -> np.ndarray:
    matrix = np.asarray(matrix, np.float64)
    if matrix.shape != (len(row_environments), len(environments)):
        raise ValueError(
            f"the matrix is {matrix.shape}, expected ({len(row_environments)} rows, "
            f"{len(environments)} environments)"
        )
    return matrix


def _mean(values: list[float]) -> float | None:
    finite = [float(v) for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def plot_depth_forgetting(
    path: Path,
    matrices: dict[str, np.ndarray],
    row_labels: Sequence[str],
    environments: Sequence[str],
    error_name: str,
) -> None:
    """A heat map per learner of one error's matrix (rows: after which scene; columns: the
    held-out environment), each cell annotated with its value, one colour scale for all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = [m for m in matrices.values() if np.isfinite(m).any()]
    low = min(float(np.nanmin(m)) for m in values) if values else 0.0
    high = max(float(np.nanmax(m)) for m in values) if values else 1.0
    figure, axes_row = plt.subplots(
        1,
        len(matrices),
        figsize=(1.6 + 1.7 * len(environments) * len(matrices), 1.2 + 0.45 * len(row_labels)),
        squeeze=False,
    )
    for axes, (learner, matrix) in zip(axes_row[0], matrices.items(), strict=True):
        image = axes.imshow(matrix, cmap="viridis_r", vmin=low, vmax=high, aspect="auto")
        for (row, column), value in np.ndenumerate(matrix):
            if np.isfinite(value):  # light text on the dark (high-error) end of viridis_r
                dark = (value - low) > 0.6 * (high - low)
                colour = "white" if dark else "black"
                axes.text(
                    column, row, f"{value:.3f}", ha="center", va="center", fontsize=8, color=colour
                )
        axes.set_xticks(range(len(environments)), environments, rotation=20, ha="right")
        axes.set_yticks(range(len(row_labels)), row_labels if axes is axes_row[0][0] else [])
        axes.set_title(learner)
    figure.colorbar(image, ax=list(axes_row[0]), label=f"{error_name} on held-out frames")
    figure.suptitle(f"Depth after each scene ({error_name}; rows: after which scene)", y=1.04)
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
