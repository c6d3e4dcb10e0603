"""The live viewer draws a scene as its frames arrive (path, keyframes, map, loops, the latest
image) and never stops the run: a port in use, a failing draw or a server that cannot start give
one warning each and the observer goes on returning."""

from __future__ import annotations

import logging
import time
from types import SimpleNamespace

import numpy as np
import torch
import viser
from tests.viewer.support import circle_poses

from continual_slam.adaptation.scene import FrameOutcome
from continual_slam.evaluation.frame_diagnostics import FrameRecord
from continual_slam.slam.dense_map import DenseMap
from continual_slam.viewer import drawing, live
from continual_slam.viewer.live import LiveViewer

FRAMES = 12


class FakeSlam:
    """What the viewer reads of a backend: its dense map, loop records and trajectory."""

    def __init__(self, poses: np.ndarray) -> None:
        self.poses = poses
        self.dense_map = DenseMap(keyframe_every=5, min_depth_m=0.1)
        self.loops: list = []

    def trajectory(self):
        return np.arange(len(self.poses)), self.poses


def feed(viewer: LiveViewer, frames: int = FRAMES, close_loop_at: int | None = None) -> FakeSlam:
    poses = circle_poses(frames)
    slam = FakeSlam(poses[:0])
    observe = viewer.observer("00_kitti_like_kitti_like_00")
    for row in range(frames):
        image = torch.rand(3, 8, 24)
        slam.poses = poses[: row + 1]
        if slam.dense_map.is_keyframe(row):
            slam.dense_map.add_keyframe(row, image, torch.full((1, 8, 24), 2.0), torch.eye(3))
        closed = row == close_loop_at
        if closed:
            slam.loops.append(SimpleNamespace(key_earlier=0, key_later=row, accepted=True))
            slam.poses = poses[: row + 1] * 1.0
        adaptation = SimpleNamespace(window=[SimpleNamespace(image=image)], slam=slam)
        outcome = FrameOutcome(
            frame_index=row,
            used=True,
            skip_reason=None,
            adapted=True,
            T_world_cam=poses[row],
            T_prev_cur=None,
            depth=(row, torch.full((8, 24), 3.0)),
            loop_closed=closed,
            record=FrameRecord(row, timestamp_s=0.1 * row, step_seconds=0.5),
        )
        observe(adaptation, outcome)
    return slam


def wait_for(predicate, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "the viewer did not draw in time"
        time.sleep(0.05)


def segments(viewer: LiveViewer, name: str) -> int:
    handle = viewer.server.scene.get_handle_by_name(name)
    return 0 if handle is None else len(handle.points)


def test_frames_are_drawn_as_they_arrive():
    viewer = LiveViewer(port=0)
    try:
        feed(viewer, close_loop_at=FRAMES - 1)
        # the title is the last thing a draw sets: once it counts every frame, all is drawn
        wait_for(lambda: f"{FRAMES} used frames" in viewer._title.content)
        assert segments(viewer, drawing.NODE_ESTIMATE) == FRAMES - 1
        assert segments(viewer, drawing.NODE_LOOPS_ACCEPTED) == 1
        scene = viewer.server.scene
        frustums = [
            f"{drawing.NODE_KEYFRAMES}/{i:06d}" for i in range(0, FRAMES, live.KEYFRAME_EVERY)
        ]
        assert all(scene.get_handle_by_name(name) is not None for name in frustums)
        clouds = [f"{drawing.NODE_MAP}/{key:06d}" for key in (0, 5, 10)]
        assert all(len(scene.get_handle_by_name(name).points) > 0 for name in clouds)
        camera = scene.get_handle_by_name(drawing.NODE_CAMERA)
        assert np.allclose(camera.position, circle_poses(FRAMES)[-1, :3, 3])
        assert not viewer.failed
    finally:
        viewer.close()


def test_a_port_in_use_moves_the_viewer_to_the_next_one(caplog):
    taken = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        with caplog.at_level(logging.WARNING, logger=live.__name__):
            viewer = LiveViewer(port=taken.get_port())
        try:
            assert f"port {taken.get_port()} is in use" in caplog.text
            assert viewer.server.get_port() != taken.get_port() and not viewer.failed
        finally:
            viewer.close()
    finally:
        taken.stop()


def test_a_failing_draw_warns_once_and_the_run_goes_on(monkeypatch, caplog):
    def broken(*args, **kwargs):
        raise ConnectionError("the browser went away")

    monkeypatch.setattr(drawing, "draw_path", broken)
    viewer = LiveViewer(port=0)
    try:
        with caplog.at_level(logging.WARNING, logger=live.__name__):
            feed(viewer)
            wait_for(lambda: viewer.failed)
            feed(viewer)  # later frames: no error, no second warning
        warnings = [r for r in caplog.records if "the run goes on" in r.getMessage()]
        assert len(warnings) == 1 and "the browser went away" in warnings[0].getMessage()
    finally:
        viewer.close()


def test_a_server_that_cannot_start_warns_and_observes_nothing(monkeypatch, caplog):
    def refuse(**kwargs):
        raise OSError("address not available")

    monkeypatch.setattr(viser, "ViserServer", refuse)
    with caplog.at_level(logging.WARNING, logger=live.__name__):
        viewer = LiveViewer(host="192.0.2.1", port=8080)
    assert viewer.failed and viewer.server is None
    assert "could not start on 192.0.2.1:8080 (address not available)" in caplog.text
    feed(viewer)  # the observer returns at once
    viewer.close()


def test_a_single_frame_scene_draws_its_camera():
    viewer = LiveViewer(port=0)
    try:
        feed(viewer, frames=1)
        wait_for(lambda: viewer.server.scene.get_handle_by_name(drawing.NODE_CAMERA) is not None)
        assert viewer.server.scene.get_handle_by_name(drawing.NODE_ESTIMATE) is None
    finally:
        viewer.close()
