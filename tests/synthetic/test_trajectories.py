import numpy as np
import pytest

from continual_slam.synthetic.environments import list_environments
from continual_slam.synthetic.motion import camera_rotation
from continual_slam.synthetic.route import build_path
from continual_slam.synthetic.scene import SyntheticScene

ENVIRONMENTS = [name for name, _ in list_environments()]


@pytest.fixture(scope="module", params=ENVIRONMENTS)
def open_scene(request):
    return SyntheticScene(request.param, 1, 600, 16, 48)


@pytest.fixture(scope="module", params=ENVIRONMENTS)
def loop_scene(request):
    return SyntheticScene(request.param, 0, 1300, 16, 48)


def test_speed_times_dt_matches_the_distance_between_ground_truth_poses(open_scene):
    positions = open_scene.T_world_cam[:, :3, 3]
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    speeds, times = open_scene.speeds_mps, open_scene.times_s
    driven = 0.5 * (speeds[1:] + speeds[:-1]) * np.diff(times)
    np.testing.assert_allclose(steps, driven, atol=0.01, rtol=0.005)
    assert steps.sum() > 50.0


def test_poses_are_rigid_and_start_at_the_identity(open_scene):
    T = open_scene.T_world_cam
    np.testing.assert_allclose(T[0], np.eye(4), atol=1e-9)
    R = T[:, :3, :3]
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    assert np.all(np.diff(open_scene.times_s) > 0)


def test_drives_turn_change_speed_and_stop(open_scene):
    T = open_scene.trajectory.T_city_cam
    heading = np.unwrap(np.arctan2(T[:, 0, 2], T[:, 2, 2]))
    assert np.abs(np.diff(heading)).sum() > np.radians(80), "no turn"
    speeds = open_scene.speeds_mps
    moving = speeds > 0.5
    assert speeds[moving].max() - speeds[moving].min() > 1.0
    steps = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    standing = np.flatnonzero(steps < 1e-9)
    assert len(standing) >= 5, "no stop"
    assert any(start > 0 for start, _ in open_scene.trajectory.stops), "no stop after starting"
    # Standing still means exactly the same pose: the online loop's distance skip relies on it.
    assert np.allclose(speeds[standing], 0.0)


def test_the_camera_stays_on_the_road_clear_of_every_box(open_scene):
    positions = open_scene.trajectory.T_city_cam[:, :3, 3]
    assert not open_scene.layout.boxes.contains(positions, margin_m=0.5).any()
    np.testing.assert_allclose(positions[:, 1], -open_scene.env.camera_height_m)


def test_open_scenes_never_revisit(open_scene):
    assert not open_scene.is_loop and open_scene.first_revisit_frame is None


def test_loop_scenes_revisit_their_start(loop_scene):
    assert loop_scene.is_loop
    revisit = loop_scene.first_revisit_frame
    assert revisit is not None, f"{loop_scene.name} did not come back within 1300 frames"
    positions = loop_scene.T_world_cam[:, :3, 3]
    start = np.linalg.norm(positions[: revisit // 2] - positions[revisit], axis=1).min()
    assert start < 3.0  # it returns to the place it drove through first


def test_generation_is_deterministic_and_scenes_differ():
    a = SyntheticScene("kitti_like", 3, 50, 16, 48)
    b = SyntheticScene("kitti_like", 3, 50, 16, 48)
    c = SyntheticScene("kitti_like", 5, 50, 16, 48)
    np.testing.assert_array_equal(a.T_world_cam, b.T_world_cam)
    np.testing.assert_array_equal(a.times_s, b.times_s)
    np.testing.assert_array_equal(a.layout.boxes.lo, b.layout.boxes.lo)
    np.testing.assert_array_equal(a.render(10).rgb, b.render(10).rgb)
    assert a.seed != c.seed and not np.array_equal(a.layout.boxes.lo, c.layout.boxes.lo)


def test_camera_rotation_faces_the_heading_and_pitches_down():
    R = camera_rotation(np.array([np.pi / 2]), np.array([0.1]), np.array([0.0]))[0]
    forward = R[:, 2]
    assert forward[0] > 0.99 and forward[1] == pytest.approx(np.sin(0.1))  # east, tilted down
    np.testing.assert_allclose(R[:, 1] @ forward, 0.0, atol=1e-12)


@pytest.mark.parametrize("drive_on_left", [False, True])
def test_path_keeps_its_lane_and_rounds_turns(drive_on_left):
    waypoints = np.array([[0.0, 0.0], [0.0, 60.0], [60.0, 60.0]])  # north, then right turn east
    path = build_path(waypoints, lane_offset_m=2.0, turn_radius_m=8.0, drive_on_left=drive_on_left)
    side = -1.0 if drive_on_left else 1.0
    np.testing.assert_allclose(path.xz_m[path.s_m < 40, 0], side * 2.0, atol=1e-9)
    end = path.s_m > path.length_m - 20
    np.testing.assert_allclose(path.xz_m[end, 1], 60.0 - side * 2.0, atol=1e-9)
    steps = np.linalg.norm(np.diff(path.xz_m, axis=0), axis=1)
    np.testing.assert_allclose(steps, np.diff(path.s_m), rtol=1e-3)  # continuous, unit speed
    assert path.heading_rad[-1] == pytest.approx(np.pi / 2)
    assert path.curvature.max() == pytest.approx(1 / 8.0)  # a right turn turns clockwise
