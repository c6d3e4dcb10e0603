"""A trajectory's heading change from its poses."""

import numpy as np
import pytest

from continual_slam.evaluation.heading import heading_change_deg, headings_rad


def _poses(headings_deg, step_m=1.0):
    """(N, 4, 4) KITTI camera poses (y down) driving forward with these headings."""
    poses = np.tile(np.eye(4), (len(headings_deg), 1, 1))
    position = np.zeros(3)
    for i, heading in enumerate(np.radians(headings_deg)):
        c, s = np.cos(heading), np.sin(heading)
        poses[i, :3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
        position = position + step_m * poses[i, :3, 2]
        poses[i, :3, 3] = position
    return poses


def test_a_straight_drive_does_not_turn_and_a_corner_turns_90_degrees():
    assert heading_change_deg(_poses([0.0] * 10)) == pytest.approx(0.0)
    corner = _poses(np.r_[np.zeros(5), np.linspace(0, 90, 10), np.full(5, 90.0)])
    assert heading_change_deg(corner) == pytest.approx(90.0)
    back = _poses(np.r_[np.linspace(0, -90, 10), np.linspace(-90, 0, 10)])
    assert heading_change_deg(back) == pytest.approx(90.0)  # turning back keeps the range


def test_a_lap_is_unwrapped_to_360_degrees_and_shapes_are_checked():
    lap = _poses(np.linspace(0.0, 360.0, 73))
    assert heading_change_deg(lap) == pytest.approx(360.0)
    assert np.degrees(headings_rad(lap))[-1] == pytest.approx(360.0)
    assert heading_change_deg(lap[:1]) == 0.0
    with pytest.raises(ValueError, match=r"\(N, 4, 4\)"):
        headings_rad(np.eye(4))
