"""Map accuracy, completeness and F-score on clouds with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from continual_slam.evaluation.map_metrics import map_quality, nearest_distances_m

SPACING_M = 0.5


def grid(n: int = 6) -> np.ndarray:
    """(n^3, 3) points on a cubic grid SPACING_M apart."""
    axis = np.arange(n) * SPACING_M
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)


def test_the_reference_against_itself_is_perfect():
    reference = grid()
    quality = map_quality(reference, reference)
    for name in ("accuracy", "completeness"):
        assert quality[f"{name}_mean_m"] == 0.0 and quality[f"{name}_median_m"] == 0.0
    assert quality["chamfer_m"] == 0.0
    for suffix in ("20cm", "50cm", "100cm"):
        assert quality[f"precision_{suffix}"] == quality[f"recall_{suffix}"] == 1.0
        assert quality[f"fscore_{suffix}"] == 1.0
    assert quality["points"] == quality["reference_points"] == len(reference)
    assert all(isinstance(v, (float, int)) for v in quality.values())


def test_a_shifted_copy_is_off_by_the_shift():
    """Shifted by d < spacing / 2, every point's nearest neighbour is its own shifted copy."""
    reference, d = grid(), 0.1
    shifted = reference + np.array([d, 0.0, 0.0])
    quality = map_quality(shifted, reference, thresholds_m=(0.05, 0.2))
    for name in ("accuracy_mean_m", "accuracy_median_m", "completeness_mean_m", "chamfer_m"):
        assert quality[name] == pytest.approx(d)
    assert quality["precision_20cm"] == quality["recall_20cm"] == quality["fscore_20cm"] == 1.0
    assert quality["precision_5cm"] == quality["recall_5cm"] == quality["fscore_5cm"] == 0.0


def test_half_a_map_is_accurate_but_half_complete():
    reference = grid(4)
    kept = reference[reference[:, 0] < 0.75]  # the two of four x-layers nearest x = 0
    missing = reference[reference[:, 0] >= 0.75]
    brute_force = np.sqrt(((missing[:, None] - kept[None]) ** 2).sum(-1)).min(axis=1)
    expected_completeness = brute_force.sum() / len(reference)  # the kept half contributes 0
    quality = map_quality(kept, reference)
    assert quality["accuracy_mean_m"] == 0.0 and quality["precision_20cm"] == 1.0
    assert quality["recall_20cm"] == 0.5
    assert quality["fscore_20cm"] == pytest.approx(2 * 0.5 / 1.5)
    assert quality["completeness_mean_m"] == pytest.approx(expected_completeness)
    assert quality["completeness_mean_m"] == pytest.approx((0.5 + 1.0) / 2 / 2)
    assert quality["chamfer_m"] == pytest.approx(expected_completeness / 2)


def test_an_empty_map_scores_zero_and_an_empty_reference_raises():
    quality = map_quality(np.zeros((0, 3)), grid(2))
    assert quality["accuracy_mean_m"] is None and quality["completeness_median_m"] is None
    assert quality["chamfer_m"] is None
    assert quality["precision_50cm"] == quality["recall_50cm"] == quality["fscore_50cm"] == 0.0
    assert quality["points"] == 0 and quality["reference_points"] == 8
    with pytest.raises(ValueError, match="reference cloud is empty"):
        map_quality(grid(2), np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        map_quality(np.zeros((4, 2)), grid(2))


def test_nearest_distances_match_brute_force():
    rng = np.random.default_rng(0)
    points, reference = rng.normal(size=(30, 3)), rng.normal(size=(20, 3))
    brute_force = np.sqrt(((points[:, None] - reference[None]) ** 2).sum(-1)).min(axis=1)
    np.testing.assert_allclose(nearest_distances_m(points, reference), brute_force)
