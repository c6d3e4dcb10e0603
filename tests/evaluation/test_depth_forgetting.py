"""BWT and FWT of the depth accuracy matrix (GEM's definitions, environments as tasks)."""

from __future__ import annotations

import numpy as np
import pytest

from continual_slam.evaluation.depth_forgetting import (
    backward_transfer,
    forward_transfer,
    plot_depth_forgetting,
)

ENVIRONMENTS = ["c", "k", "r"]
# start (pre-trained on c), after k1, after r1, after k2
TRAINED = [["c"], ["k"], ["r"], ["k"]]
MATRIX = np.array(
    [
        [0.90, 0.50, 0.40],
        [0.85, 0.80, 0.45],
        [0.80, 0.70, 0.75],
        [0.70, 0.85, 0.60],
    ]
)


def test_backward_transfer_compares_the_last_row_with_each_environments_last_training():
    # c last trained at the start (0.90 -> 0.70), r at row 2 (0.75 -> 0.60); k at the last row
    # is left out
    expected = ((0.70 - 0.90) + (0.60 - 0.75)) / 2
    assert backward_transfer(MATRIX, ENVIRONMENTS, TRAINED) == pytest.approx(expected)


def test_forward_transfer_compares_the_row_before_first_deployment_with_the_start():
    # k first deployed at row 1 (left out: nothing came before but the start); r at row 2:
    # row 1's 0.45 against the start's 0.40
    assert forward_transfer(MATRIX, ENVIRONMENTS, TRAINED) == pytest.approx(0.05)


def test_transfers_are_none_without_an_environment_they_apply_to():
    one_scene = MATRIX[:2]
    assert forward_transfer(one_scene, ENVIRONMENTS, TRAINED[:2]) is None
    assert backward_transfer(MATRIX[:1], ENVIRONMENTS, TRAINED[:1]) is None


def test_unscored_cells_are_left_out_of_the_means():
    matrix = MATRIX.copy()
    matrix[3, 0] = np.nan
    assert backward_transfer(matrix, ENVIRONMENTS, TRAINED) == pytest.approx(0.60 - 0.75)


def test_a_matrix_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="expected"):
        backward_transfer(MATRIX[:, :2], ENVIRONMENTS, TRAINED)


def test_the_heat_map_is_written(tmp_path):
    path = tmp_path / "forgetting.png"
    matrices = {"generalizer": MATRIX, "expert": MATRIX[::-1]}
    plot_depth_forgetting(path, matrices, ["start", "k1", "r1", "k2"], ENVIRONMENTS, "abs_rel")
    assert path.stat().st_size > 0
