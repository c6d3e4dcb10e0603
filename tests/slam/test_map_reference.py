"""The dense map scored against the world: the reference cloud (ground-truth depth along the
ground-truth poses, through the map's own path) and the backend's map_* metrics and files."""

from __future__ import annotations

import io
import json
import logging

import numpy as np
import pytest
import torch
from tests.slam.support import (
    GroundTruthDepthNet,
    GroundTruthPoseNet,
    noisy_steps,
    thumbnail_descriptor,
)

from continual_slam.evaluation.map_metrics import map_quality
from continual_slam.slam import DenseMap, GtsamBackend, LoopDetector
from continual_slam.slam.base import SceneGroundTruth
from continual_slam.slam.dense_map import GroundTruthView, read_ply

FRAMES = 20  # five keyframes, before any revisit: no loops
QUALITY_KEYS = set(map_quality(np.zeros((1, 3)), np.zeros((1, 3))))


class ScaledDepthNet(GroundTruthDepthNet):
    """The true depth, 10 % too far: a DepthNet with a scale error."""

    def forward(self, image):
        output = super().forward(image)
        output.depth = output.depth * 1.1
        return output


def exact_steps(loop_scene) -> list[np.ndarray]:
    T = loop_scene.T_world_cam
    return [np.linalg.inv(T[k - 1]) @ T[k] for k in range(1, len(T))]


def ground_truth(loop_scene, depth_of=None) -> SceneGroundTruth:
    return SceneGroundTruth(loop_scene.T_world_cam, depth_of or (lambda i: loop_scene.depth_m[i]))


def make_backend(keyframe_every: int = 4) -> GtsamBackend:
    return GtsamBackend(
        detector=LoopDetector(
            similarity_threshold=0.9, exclude_recent=20, cooldown=3, search_every=1
        ),
        dense_map=DenseMap(keyframe_every=keyframe_every),
        descriptor=thumbnail_descriptor,
    )


def run(backend, loop_scene, steps, frames=FRAMES, depth_net=None) -> GtsamBackend:
    backend.reset()
    backend.set_networks(
        depth_net or GroundTruthDepthNet(loop_scene), GroundTruthPoseNet(loop_scene)
    )
    for frame in loop_scene.frames[:frames]:
        backend.add_frame(frame, None if frame.index == 0 else steps[frame.index - 1])
    return backend


def map_keys(metrics: dict, prefix: str) -> set[str]:
    return {k[len(prefix) :] for k in metrics if k.startswith(prefix)}


def test_a_map_of_exact_depth_along_exact_poses_is_its_reference(loop_scene):
    """Same depth limits and voxel grids as the map: with nothing wrong, not a bit differs;
    10 % too much depth scores clearly worse."""
    T, frames = loop_scene.T_world_cam, loop_scene.frames
    views = {
        k: GroundTruthView(frames[k].image, loop_scene.depth_m[k], frames[k].K, T[k])
        for k in range(0, 24, 4)
    }
    dense, scaled = DenseMap(keyframe_every=4), DenseMap(keyframe_every=4)
    for k, view in views.items():
        dense.add_keyframe(k, view.image, view.depth_m, view.K)
        scaled.add_keyframe(k, view.image, view.depth_m * 1.1, view.K)
    reference, reference_colours = dense.reference_points(views)
    points, colours = dense.world_points(T)
    assert len(reference) > 10_000
    np.testing.assert_array_equal(points, reference)
    np.testing.assert_array_equal(colours, reference_colours)
    assert torch.isinf(loop_scene.depth_m[0]).any()  # sky, dropped from both alike

    exact = map_quality(points, reference)
    assert exact["accuracy_mean_m"] == exact["completeness_mean_m"] == 0.0
    assert exact["fscore_20cm"] == exact["fscore_50cm"] == exact["fscore_100cm"] == 1.0
    worse = map_quality(scaled.world_points(T)[0], reference)
    assert worse["accuracy_mean_m"] > 0.3 and worse["completeness_mean_m"] > 0.1
    assert worse["fscore_20cm"] < 0.5 and worse["fscore_100cm"] < 0.9


def test_write_outputs_with_ground_truth_scores_the_map(loop_scene, tmp_path):
    backend = run(make_backend(), loop_scene, exact_steps(loop_scene))
    metrics = backend.write_outputs(tmp_path, ground_truth(loop_scene))
    for prefix in ("map_", "map_aligned_", "map_odometry_"):
        assert QUALITY_KEYS <= map_keys(metrics, prefix), prefix
        assert metrics[f"{prefix}fscore_20cm"] == pytest.approx(1.0)
        assert metrics[f"{prefix}accuracy_mean_m"] < 1e-6
        assert metrics[f"{prefix}completeness_mean_m"] < 1e-6
    assert metrics["map_keyframes_scored"] == 5
    json.dumps(metrics, allow_nan=False)  # plain values for metrics.json
    assert all(v is None or type(v) in (int, float) for k, v in metrics.items() if "map" in k)

    points, _ = read_ply(tmp_path / "map.ply")
    reference, reference_colours = read_ply(tmp_path / "map_reference.ply")
    assert metrics["map_points"] == len(points) == metrics["map_reference_points"]
    np.testing.assert_allclose(points, reference, atol=1e-5)
    assert reference_colours.std() > 10  # the keyframe images' colours
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    scaled = run(
        make_backend(), loop_scene, exact_steps(loop_scene), depth_net=ScaledDepthNet(loop_scene)
    )
    worse = scaled.write_outputs(tmp_path / "scaled", ground_truth(loop_scene))
    assert worse["map_accuracy_mean_m"] > 0.3 and worse["map_fscore_20cm"] < 0.5
    assert worse["map_reference_points"] == metrics["map_reference_points"]


@pytest.mark.parametrize(
    "truth",
    [None, SceneGroundTruth(), SceneGroundTruth(T_world_cam=np.tile(np.eye(4), (FRAMES, 1, 1)))],
    ids=["none", "empty", "poses_only"],
)
def test_without_ground_truth_depth_and_poses_nothing_is_scored(loop_scene, tmp_path, truth):
    backend = run(make_backend(), loop_scene, exact_steps(loop_scene))
    metrics = backend.write_outputs(tmp_path, truth)
    assert {k for k in metrics if k.startswith("map")} == {"map_points"}
    names = {p.name for p in tmp_path.iterdir()}
    assert "map.png" in names and "map_reference.ply" not in names


def test_keyframes_without_ground_truth_depth_are_left_out(loop_scene, tmp_path, caplog):
    backend = run(make_backend(), loop_scene, exact_steps(loop_scene))
    some = ground_truth(loop_scene, lambda i: loop_scene.depth_m[i] if i < 10 else None)
    with caplog.at_level(logging.INFO, logger="continual_slam.slam.gtsam_backend"):
        metrics = backend.write_outputs(tmp_path / "some", some)
    assert "over 3 of 5 keyframes" in caplog.text
    assert metrics["map_keyframes_scored"] == 3  # keyframes 0, 4 and 8
    assert metrics["map_accuracy_mean_m"] < 1e-6  # the others' points are not held against it
    assert metrics["map_aligned_points"] < metrics["map_points"]

    caplog.clear()
    with caplog.at_level(logging.INFO, logger="continual_slam.slam.gtsam_backend"):
        metrics = backend.write_outputs(tmp_path / "none", ground_truth(loop_scene, lambda i: None))
    assert "no map metrics: none of the 5 keyframes has ground-truth depth" in caplog.text
    assert {k for k in metrics if k.startswith("map")} == {"map_points"}
    assert not (tmp_path / "none" / "map_reference.ply").exists()

    wrong_size = ground_truth(loop_scene, lambda i: torch.ones(1, 8, 8))
    with pytest.raises(ValueError, match="ground-truth depth of frame 0 is"):
        backend.write_outputs(tmp_path / "wrong", wrong_size)


def test_loop_closure_shows_in_the_map_and_alignment_needs_a_turn(loop_scene, tmp_path, caplog):
    """Drifting odometry over two laps: the optimised map is much closer to the world than the
    map along the odometry, and the rigid fit brings it closer still."""
    steps = noisy_steps(loop_scene.T_world_cam, seed=0)
    backend = run(make_backend(keyframe_every=8), loop_scene, steps, frames=None)
    metrics = backend.write_outputs(tmp_path, ground_truth(loop_scene))
    assert metrics["loops_accepted"] >= 5
    assert metrics["map_odometry_accuracy_mean_m"] > 3 * metrics["map_accuracy_mean_m"]
    assert metrics["map_odometry_fscore_50cm"] < metrics["map_fscore_50cm"] - 0.3
    assert metrics["map_aligned_accuracy_mean_m"] < metrics["map_accuracy_mean_m"]
    assert metrics["map_aligned_points"] == metrics["map_points"]  # moved, not re-voxelised

    straight = run(make_backend(), loop_scene, exact_steps(loop_scene), frames=4)
    with caplog.at_level(logging.INFO, logger="continual_slam.slam.gtsam_backend"):
        metrics = straight.write_outputs(tmp_path / "straight", ground_truth(loop_scene))
    assert "no aligned map metrics" in caplog.text
    assert all(metrics[f"map_aligned_{name}"] is None for name in QUALITY_KEYS)
    assert metrics["map_fscore_20cm"] == pytest.approx(1.0)


def test_the_intrinsics_survive_an_in_scene_checkpoint(loop_scene, tmp_path):
    steps = exact_steps(loop_scene)
    expected = run(make_backend(), loop_scene, steps, frames=10)
    buffer = io.BytesIO()
    torch.save(run(make_backend(), loop_scene, steps, frames=10).state_dict(), buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)
    assert state["intrinsics"].shape == (10, 3, 3)
    resumed = make_backend()
    resumed.set_networks(GroundTruthDepthNet(loop_scene), GroundTruthPoseNet(loop_scene))
    resumed.load_state_dict(state)
    for name, backend in [("expected", expected), ("resumed", resumed)]:
        backend.write_outputs(tmp_path / name, ground_truth(loop_scene))
    assert (tmp_path / "expected" / "map_reference.ply").read_bytes() == (
        tmp_path / "resumed" / "map_reference.ply"
    ).read_bytes()
