"""How well a reconstructed point map matches the world's geometry.

The measures of Tanks and Temples (Knapitsch et al., "Tanks and Temples: Benchmarking
Large-Scale Scene Reconstruction", SIGGRAPH 2017): accuracy asks whether the map's points lie on
the reference surface, completeness whether the reference surface is covered by the map; at a
distance threshold tau they become precision, recall and their harmonic mean, the F-score.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

DEFAULT_THRESHOLDS_M = (0.2, 0.5, 1.0)


def nearest_distances_m(points: np.ndarray, reference_points: np.ndarray) -> np.ndarray:
    """(P,) float64 distance in metres of each of the (P, 3) points to its nearest point of the
    (Q, 3) reference; Q must be at least 1."""
    points = _as_cloud(points, "points")
    reference_points = _as_cloud(reference_points, "reference_points")
    if len(reference_points) == 0:
        raise ValueError("the reference cloud is empty: no distance can be measured to it")
    if len(points) == 0:
        return np.zeros(0, np.float64)
    distances, _ = cKDTree(reference_points).query(points, k=1)
    return np.asarray(distances, np.float64)


def map_quality(
    map_points: np.ndarray,
    reference_points: np.ndarray,
    thresholds_m: Sequence[float] = DEFAULT_THRESHOLDS_M,
) -> dict:
    """Accuracy, completeness, chamfer distance and precision / recall / F-score per threshold.

    map_points: (P, 3) metres; reference_points: (Q, 3) metres, same frame. Keys:
    ``accuracy_mean_m`` / ``accuracy_median_m`` (map -> nearest reference point),
    ``completeness_mean_m`` / ``completeness_median_m`` (reference -> nearest map point),
    ``chamfer_m`` = (accuracy_mean + completeness_mean) / 2 (the symmetric mean, so it is on
    the scale of the two distances), and per threshold tau, named in whole centimetres
    (``precision_20cm``): ``precision`` (fraction of map points closer than tau to the
    reference), ``recall`` (fraction of reference points closer than tau to the map),
    ``fscore`` = 2 P R / (P + R) (0 when both are 0); ``points`` and ``reference_points``
    counts. Plain floats and ints.

    An empty map has no distances (None) and precision, recall and F-score 0; an empty
    reference raises ValueError (nothing to score against).
    """
    map_points = _as_cloud(map_points, "map_points")
    reference_points = _as_cloud(reference_points, "reference_points")
    if len(reference_points) == 0:
        raise ValueError("the reference cloud is empty: a map cannot be scored against it")
    accuracy = nearest_distances_m(map_points, reference_points)
    completeness = (
        nearest_distances_m(reference_points, map_points) if len(map_points) else np.zeros(0)
    )
    result: dict = {
        "accuracy_mean_m": _mean(accuracy),
        "accuracy_median_m": _median(accuracy),
        "completeness_mean_m": _mean(completeness),
        "completeness_median_m": _median(completeness),
    }
    result["chamfer_m"] = (
        None
        if result["accuracy_mean_m"] is None
        else (result["accuracy_mean_m"] + result["completeness_mean_m"]) / 2.0
    )
    for tau in thresholds_m:
        suffix = f"{round(float(tau) * 100)}cm"
        precision = float((accuracy < tau).mean()) if len(accuracy) else 0.0
        recall = float((completeness < tau).mean()) if len(completeness) else 0.0
        total = precision + recall
        result[f"precision_{suffix}"] = precision
        result[f"recall_{suffix}"] = recall
        result[f"fscore_{suffix}"] = 2.0 * precision * recall / total if total > 0 else 0.0
    result["points"] = len(map_points)
    result["reference_points"] = len(reference_points)
    return result


def _as_cloud(points: np.ndarray, name: str) -> np.ndarray:
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (N, 3), got {points.shape}")
    return points


def _mean(values: np.ndarray) -> float | None:
    return float(values.mean()) if len(values) else None


def _median(values: np.ndarray) -> float | None:
    return float(np.median(values)) if len(values) else None
