"""The scene `cslam view` builds, read back from viser's server-side API: the three paths, one
frustum per keyframe with its picture, the map coloured by image or by error, the loops as links
between the poses they join, the replay at any frame, and a recording that holds the scene."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from tests.viewer.support import (
    LOOPS,
    MAP_POINTS,
    REFERENCE_POINTS,
    SCENE,
    USED_FRAMES,
    write_run_folder,
)

from continual_slam.viewer import drawing
from continual_slam.viewer.app import RunViewer, save_recording
from continual_slam.viewer.run_folder import load_scene
from continual_slam.viewer.scene_view import SceneView, keyframe_rows


def node(server, name):
    handle = server.scene.get_handle_by_name(name)
    assert handle is not None, f"no node {name}"
    return handle


def test_the_scene_holds_every_path_keyframe_map_point_and_loop(server, tmp_path):
    run = write_run_folder(tmp_path / "run")
    data = load_scene(run / "scenes" / SCENE)
    view = SceneView(server.scene, data)
    for name, poses in (
        (drawing.NODE_ESTIMATE, data.T_world_cam),
        (drawing.NODE_ODOMETRY, data.T_world_cam_odometry),
        (drawing.NODE_TRUTH, data.T_world_cam_truth),
    ):
        segments = node(server, name).points
        assert segments.shape == (len(USED_FRAMES) - 1, 2, 3)
        assert np.allclose(segments[:, 0], poses[:-1, :3, 3], atol=1e-5)
    keyframes = [n for n in view.handles if n.startswith(drawing.NODE_KEYFRAMES + "/")]
    assert len(keyframes) == len(keyframe_rows(len(USED_FRAMES), 40)) == len(USED_FRAMES)
    assert node(server, f"{drawing.NODE_KEYFRAMES}/000004").image.shape == (16, 48, 3)
    assert len(node(server, drawing.NODE_MAP).points) == MAP_POINTS
    assert len(node(server, drawing.NODE_REFERENCE).points) == REFERENCE_POINTS
    accepted = node(server, drawing.NODE_LOOPS_ACCEPTED).points
    assert len(accepted) == sum(reason == "accepted" for *_, reason in LOOPS)
    earlier, later = data.pose_index(LOOPS[0][0]), data.pose_index(LOOPS[0][1])
    assert np.allclose(accepted[0], data.T_world_cam[[earlier, later], :3, 3], atol=1e-5)
    assert len(node(server, drawing.NODE_LOOPS_REJECTED).points) == 1


def test_map_colouring_layers_and_replay(server, tmp_path):
    run = write_run_folder(tmp_path / "run")
    view = SceneView(server.scene, load_scene(run / "scenes" / SCENE))
    image_colours = node(server, drawing.NODE_MAP).colors.copy()
    view.set_map_colouring("error to reference")
    error_colours = node(server, drawing.NODE_MAP).colors
    assert not np.array_equal(image_colours, error_colours)
    assert len(np.unique(error_colours[:40], axis=0)) == 1  # every exact point one colour
    view.set_layer_visible("map", False)
    assert not node(server, drawing.NODE_MAP).visible
    view.set_layer_visible("keyframes", False)
    assert not node(server, f"{drawing.NODE_KEYFRAMES}/000000").visible
    frame = view.show_frame(3)
    assert frame.frame_index == 4 and frame.image.shape == frame.depth.shape == (16, 48, 3)
    assert frame.row["timestamp_s"] == pytest.approx(0.4)
    assert len(node(server, drawing.NODE_PATH_SO_FAR).points) == 3
    assert np.allclose(node(server, drawing.NODE_CAMERA).position, view.data.T_world_cam[3, :3, 3])
    with pytest.raises(ValueError, match="map colouring"):
        view.set_map_colouring("height")


def test_the_run_viewer_picks_runs_and_scenes_and_saves_a_recording(server, tmp_path):
    for name in ("replicate_0/runs/dual_c5/k1", "replicate_0/runs/expert_c5/k1"):
        write_run_folder(tmp_path / name)
    viewer = RunViewer(server, tmp_path)
    try:
        assert viewer.run_choice.options == (
            "replicate_0/runs/dual_c5/k1",
            "replicate_0/runs/expert_c5/k1",
        )
        assert viewer.scene_choice.value == SCENE
        assert viewer.slider.value == len(USED_FRAMES) - 1
        viewer.run_choice.value = "replicate_0/runs/expert_c5/k1"
        assert viewer.view.data.folder == tmp_path / "replicate_0/runs/expert_c5/k1/scenes" / SCENE
        viewer.slider.value = 2
        assert "**frame 2**" in viewer.numbers.content
        # a running run: its next scene appears on reload
        later = tmp_path / "replicate_0/runs/expert_c5/k1/scenes" / SCENE.replace("00_", "01_")
        write_run_folder(tmp_path / "later")
        (tmp_path / "later/scenes" / SCENE).rename(later)
        shutil.rmtree(tmp_path / "later")
        assert viewer.reload().data.folder.name == SCENE
        assert viewer.scene_choice.options == (SCENE, later.name)
        html = save_recording(server, viewer.view, tmp_path / "scene.html")
        page = html.read_text()
        assert page.startswith("<!") and len(page) > 100_000  # the client and the scene
        raw = save_recording(server, viewer.view, tmp_path / "scene.viser").read_bytes()
        assert len(raw) > 1000
        with pytest.raises(ValueError, match=r"\.html or a \.viser"):
            save_recording(server, viewer.view, tmp_path / "scene.json")
    finally:
        viewer.close()
