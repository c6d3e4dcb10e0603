"""The gtsam backend end to end: detection, verification, optimisation, outputs, bad input."""

from __future__ import annotations

import functools
import json
import logging

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from tests.slam.support import (
    FIRST_LAP_FRAMES,
    GroundTruthDepthNet,
    GroundTruthPoseNet,
    ate_m,
    noisy_steps,
    pose_output,
    thumbnail_descriptor,
)
from tests.testing.configs import compose_config

from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import SLAM_BACKENDS
from continual_slam.slam import (
    DenseMap,
    GtsamBackend,
    LoopDetector,
    OdometryBackend,
    PoseGraph,
)
from continual_slam.slam.dense_map import read_ply
from continual_slam.slam.loop_verification import ACCEPTED, NON_FINITE_POSE


def run_scene(backend, loop_scene, depth_net, pose_net, steps, frames=None):
    backend.reset()
    backend.set_networks(depth_net, pose_net)
    for frame in loop_scene.frames[:frames]:
        backend.add_frame(frame, None if frame.index == 0 else steps[frame.index - 1])
    return backend


def make_backend(descriptor=thumbnail_descriptor, optimizer="isam2", **detector) -> GtsamBackend:
    settings = {
        "similarity_threshold": 0.9,
        "exclude_recent": 20,
        "search_every": 1,
        "cooldown": 3,
        **detector,
    }
    return GtsamBackend(
        detector=LoopDetector(**settings),
        pose_graph=functools.partial(PoseGraph, optimizer=optimizer),
        dense_map=DenseMap(keyframe_every=4),
        descriptor=descriptor,
    )


def test_registered_and_configured():
    assert SLAM_BACKENDS.get("gtsam") is GtsamBackend
    cfg = compose_config("train", ["slam=gtsam"])
    backend = instantiate(cfg.slam)
    assert isinstance(backend, GtsamBackend) and isinstance(backend.graph, PoseGraph)
    assert backend.detector.similarity_threshold == 0.99 and backend.loopnet is None


@pytest.mark.parametrize("optimizer", ["isam2", "lm"])
def test_loop_closure_lowers_the_ate_of_a_loop_scene(loop_scene, tmp_path, optimizer):
    """Rendered two-lap scene; odometry = ground truth with a yaw bias and noise; the loop
    transforms and depth come from ground-truth stand-ins for PoseNet and DepthNet, the
    descriptor is a tiny-image one. Proves that detection on real renderings, verification, the
    edge direction and the optimisation together remove most of the drift; it does not measure
    a trained PoseNet's loop transforms."""
    steps = noisy_steps(loop_scene.T_world_cam, seed=0)
    backend = run_scene(
        make_backend(optimizer=optimizer),
        loop_scene,
        GroundTruthDepthNet(loop_scene),
        GroundTruthPoseNet(loop_scene),
        steps,
    )
    indices, T_optimised = backend.trajectory()
    odometry_indices, T_odometry = backend.odometry_trajectory()
    np.testing.assert_array_equal(indices, np.arange(len(loop_scene.frames)))
    np.testing.assert_array_equal(odometry_indices, indices)
    gt = loop_scene.T_world_cam
    assert ate_m(gt, T_odometry) > 5.0
    assert ate_m(gt, T_optimised) < 0.2 * ate_m(gt, T_odometry)

    summary = backend.summary()
    accepted = [r for r in backend.loops if r.accepted]
    assert summary["loops_accepted"] == len(accepted) == backend.graph.num_loops >= 5
    assert all(loop_scene.near(r.frame_earlier, r.frame_later, 6.0) for r in accepted)
    for r in accepted:  # each loop pair ends close to its true relative pose (edge direction)
        relative = np.linalg.inv(T_optimised[r.key_earlier]) @ T_optimised[r.key_later]
        truth = np.linalg.inv(gt[r.frame_earlier]) @ gt[r.frame_later]
        assert np.linalg.norm(relative[:3, 3] - truth[:3, 3]) < 0.3

    metrics = backend.write_outputs(tmp_path)
    assert metrics["loops_accepted"] == summary["loops_accepted"]
    assert metrics["loops_rejected"] == summary["loops_rejected"]
    report = json.loads((tmp_path / "loops.json").read_text())
    assert len(report["loops"]) == len(backend.loops)
    assert sum(loop["reason"] == ACCEPTED for loop in report["loops"]) == len(accepted)
    first = next(loop for loop in report["loops"] if loop["reason"] == ACCEPTED)
    assert {"frame_earlier", "frame_later", "similarity", "weight"} <= set(first)
    assert 0 < first["weight"] <= 1
    for loop in report["loops"]:  # judged against the scene's own odometry steps
        assert loop["reference_error"] > 0
        if loop["max_error"] is not None:
            ratio = backend.verifier.max_error_ratio
            assert loop["max_error"] == pytest.approx(ratio * loop["reference_error"])
            accepted = loop["photometric_error"] <= loop["max_error"]
            assert accepted == (loop["reason"] == ACCEPTED)
    np.testing.assert_allclose(
        read_kitti_poses(tmp_path / "trajectory_odometry.txt"), T_odometry, atol=1e-6
    )
    points, _ = read_ply(tmp_path / "map.ply")
    assert len(points) == metrics["map_points"] > 10_000
    assert (tmp_path / "map.png").stat().st_size > 0


class IdentityPoseNet(torch.nn.Module):
    """What an untrained PoseNet roughly says: no motion."""

    def forward(self, earlier, later):
        return pose_output(np.eye(4))


def test_false_candidates_are_rejected_not_inserted(loop_scene):
    """A descriptor that finds every frame alike proposes frame 0 for every later frame, and the
    PoseNet knows nothing: verification must keep every false loop out of the graph."""
    steps = noisy_steps(loop_scene.T_world_cam, seed=1)
    backend = run_scene(
        make_backend(descriptor=lambda image: torch.ones(len(image), 4) / 2, cooldown=0),
        loop_scene,
        GroundTruthDepthNet(loop_scene),
        IdentityPoseNet(),
        steps,
    )
    summary = backend.summary()
    assert summary["loops_rejected"] > 50
    assert sum(summary["loops_rejected_by_reason"].values()) == summary["loops_rejected"]
    assert backend.graph.num_loops == summary["loops_accepted"]
    accepted = [r for r in backend.loops if r.accepted]
    assert all(loop_scene.near(r.frame_earlier, r.frame_later, 3.0) for r in accepted)


class NanPoseNet(torch.nn.Module):
    def forward(self, earlier, later):
        return pose_output(np.full((4, 4), np.nan))


def test_loop_candidate_with_a_nan_pose_is_rejected_never_inserted(loop_scene, tmp_path):
    steps = noisy_steps(loop_scene.T_world_cam, seed=2)
    backend = run_scene(
        make_backend(), loop_scene, GroundTruthDepthNet(loop_scene), NanPoseNet(), steps
    )
    summary = backend.summary()
    assert summary["loops_accepted"] == 0 and backend.graph.num_loops == 0
    assert summary["loops_rejected"] >= 5
    assert summary["loops_rejected_by_reason"] == {NON_FINITE_POSE: summary["loops_rejected"]}
    _, T_optimised = backend.trajectory()
    _, T_odometry = backend.odometry_trajectory()
    assert np.all(np.isfinite(T_optimised))
    np.testing.assert_allclose(T_optimised, T_odometry, atol=1e-6)
    backend.write_outputs(tmp_path)
    text = (tmp_path / "loops.json").read_text()
    assert "NaN" not in text  # strict JSON
    assert all(loop["T_earlier_later"] is None for loop in json.loads(text)["loops"])


def test_frames_need_networks_and_well_formed_odometry(loop_scene):
    frames = loop_scene.frames
    backend = make_backend()
    with pytest.raises(RuntimeError, match="set_networks"):
        backend.add_frame(frames[0], None)
    backend.set_networks(GroundTruthDepthNet(loop_scene), GroundTruthPoseNet(loop_scene))
    with pytest.raises(ValueError, match="world frame"):
        backend.add_frame(frames[0], np.eye(4))
    backend.add_frame(frames[0], None)
    with pytest.raises(ValueError, match="first frame"):
        backend.add_frame(frames[1], None)
    with pytest.raises(ValueError, match="finite"):
        backend.add_frame(frames[1], np.full((4, 4), np.nan))
    assert len(backend.trajectory()[0]) == 1
    backend.reset()
    assert len(backend.trajectory()[0]) == 0 and backend.loops == []
    assert backend.dense_map.num_points == 0 and len(backend.detector) == 0
    with pytest.raises(RuntimeError, match="set_networks"):  # a new scene, new networks
        backend.add_frame(frames[0], None)


def test_config_backend_runs_with_real_networks_and_leaves_them_as_they_were(
    loop_scene, tmp_path, caplog
):
    """The YAML backend with untrained networks (descriptor: the depth encoder's features, with
    a warning), a detector that proposes on every frame: every stage runs on real network
    output, the networks keep their modes and batch-norm statistics."""
    cfg = compose_config(
        "train",
        [
            "slam=gtsam",
            "slam.detector.similarity_threshold=-1",
            "slam.detector.exclude_recent=2",
            "slam.dense_map.min_depth_m=0",  # untrained depth is about 0.2 m
        ],
    )
    cfg.slam.detector.search_every = 1
    cfg.slam.detector.cooldown = 0
    backend = instantiate(cfg.slam)
    torch.manual_seed(0)
    depth_net, pose_net = DepthNet(), PoseNet()
    depth_net.train()
    pose_net.eval()
    statistics = depth_net.encoder.resnet.bn1.running_mean.clone()
    steps = noisy_steps(loop_scene.T_world_cam, seed=3)
    with caplog.at_level(logging.WARNING, logger="continual_slam.slam.loop_detector"):
        run_scene(backend, loop_scene, depth_net, pose_net, steps, frames=12)
    assert "no LoopNet weights" in caplog.text
    assert depth_net.training and all(m.training for m in depth_net.modules())
    assert not pose_net.training
    torch.testing.assert_close(depth_net.encoder.resnet.bn1.running_mean, statistics)
    assert not any(p.grad is not None for p in depth_net.parameters())

    summary = backend.summary()
    assert summary["loops_accepted"] + summary["loops_rejected"] == 12 - 3 == len(backend.loops)
    assert backend.graph.num_loops == summary["loops_accepted"]
    metrics = backend.write_outputs(tmp_path / "scene")
    assert metrics["map_points"] > 0
    names = {"loops.json", "trajectory_odometry.txt", "map.ply", "map.png"}
    assert names <= {p.name for p in (tmp_path / "scene").iterdir()}


def test_odometry_backend_is_unchanged_by_the_new_interface(loop_scene, tmp_path):
    backend = OdometryBackend()
    backend.reset()
    backend.set_networks(DepthNet(), PoseNet())  # accepted and ignored
    steps = noisy_steps(loop_scene.T_world_cam, seed=4)
    for frame in loop_scene.frames[:FIRST_LAP_FRAMES]:
        backend.add_frame(frame, None if frame.index == 0 else steps[frame.index - 1])
    indices, poses = backend.trajectory()
    odometry_indices, odometry_poses = backend.odometry_trajectory()
    np.testing.assert_array_equal(indices, odometry_indices)
    np.testing.assert_array_equal(poses, odometry_poses)
    assert backend.write_outputs(tmp_path) == {} and list(tmp_path.iterdir()) == []
