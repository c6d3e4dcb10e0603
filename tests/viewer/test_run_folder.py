"""The viewer reads a run folder's files: every pose, map point, loop and picture is there, a
protocol folder's runs are found, and a malformed file is refused naming it."""

from __future__ import annotations

import numpy as np
import pytest
from tests.viewer.support import LOOPS, MAP_POINTS, SCENE, USED_FRAMES, write_run_folder

from continual_slam.errors import UserError
from continual_slam.viewer.run_folder import find_runs, load_scene, scene_names


def test_a_scene_folder_is_read_whole(tmp_path):
    run = write_run_folder(tmp_path / "run")
    assert scene_names(run) == [SCENE]
    data = load_scene(run / "scenes" / SCENE)
    assert list(data.frame_indices) == USED_FRAMES
    assert data.T_world_cam.shape == data.T_world_cam_truth.shape == (len(USED_FRAMES), 4, 4)
    assert data.T_world_cam_odometry is not None
    assert len(data.map_points) == len(data.map_error_m) == MAP_POINTS
    # the first 40 map points are the reference's own, the other 10 are 1 m off on each axis
    assert np.allclose(data.map_error_m[:40], 0, atol=1e-6)
    assert np.all(data.map_error_m[40:] > 0)
    assert [(loop.frame_earlier, loop.frame_later, loop.accepted) for loop in data.loops] == [
        (a, b, reason == "accepted") for a, b, reason in LOOPS
    ]
    assert sorted(data.images) == sorted(data.depths) == USED_FRAMES
    assert data.frames[3]["skip_reason"] == "min_distance"
    assert data.frames[4]["timestamp_s"] == pytest.approx(0.4)
    assert data.pose_index(4) == 3 and data.pose_index(3) is None


def test_a_committed_result_with_trajectories_only_is_shown(tmp_path):
    run = write_run_folder(tmp_path / "run", pictures=False)
    scene = run / "scenes" / SCENE
    for name in ("map.ply", "map_reference.ply", "loops.json", "frames.csv"):
        (scene / name).unlink()
    data = load_scene(scene)
    assert data.map_points is None and data.map_error_m is None
    assert data.loops == [] and data.frames == {} and data.images == {}


def test_a_protocol_folder_lists_every_run(tmp_path):
    for name in ("replicate_0/runs/dual_c5/k1", "replicate_1/runs/expert_c5/k1-r1"):
        write_run_folder(tmp_path / name)
    assert list(find_runs(tmp_path)) == [
        "replicate_0/runs/dual_c5/k1",
        "replicate_1/runs/expert_c5/k1-r1",
    ]
    assert list(find_runs(tmp_path / "replicate_0/runs/dual_c5/k1")) == ["."]


def test_bad_folders_and_files_are_refused_by_name(tmp_path):
    with pytest.raises(UserError, match="no run folder"):
        find_runs(tmp_path)
    run = write_run_folder(tmp_path / "run")
    scene = run / "scenes" / SCENE
    (scene / "frame_indices.txt").write_text("0\n1\n")
    with pytest.raises(UserError, match="frame_indices.txt: 2 frame indices for 12 poses"):
        load_scene(scene)
    (scene / "frame_indices.txt").unlink()
    (scene / "ground_truth.txt").write_text("1 0 0\n")
    with pytest.raises(UserError, match="ground_truth.txt"):
        load_scene(scene)
