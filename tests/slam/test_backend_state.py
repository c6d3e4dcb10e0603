"""In-scene checkpoints of the SLAM backends: a scene interrupted after frame k and resumed from
the state_dict (through torch.save and torch.load(weights_only=True)) ends bit-identical."""

from __future__ import annotations

import functools
import io
import logging
from dataclasses import asdict

import numpy as np
import pytest
import torch
from tests.slam.support import GroundTruthDepthNet, GroundTruthPoseNet, noisy_steps, pose
from tests.slam.support import thumbnail_descriptor as descriptor

from continual_slam.slam import DenseMap, GtsamBackend, LoopDetector, OdometryBackend, PoseGraph
from continual_slam.slam.loop_verification import ACCEPTED

MAX_MAP_POINTS = 30_000  # the scene's keyframes hold about 110 000: the map gets thinned

# one pytest-xdist worker runs the module, so the resume cases share each optimizer's
# uninterrupted run
pytestmark = pytest.mark.xdist_group("test_backend_state")


def make_gtsam(optimizer: str = "isam2", similarity_threshold: float = 0.9) -> GtsamBackend:
    return GtsamBackend(
        detector=LoopDetector(similarity_threshold, exclude_recent=20, cooldown=3, search_every=1),
        pose_graph=functools.partial(PoseGraph, optimizer=optimizer),
        dense_map=DenseMap(keyframe_every=4, max_points=MAX_MAP_POINTS),
        descriptor=descriptor,
    )


def round_trip(state: dict) -> dict:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=True)


def start(backend, networks):
    backend.reset()
    backend.set_networks(*networks)
    return backend


def feed(backend, frames, steps) -> None:
    for frame in frames:
        backend.add_frame(frame, None if frame.index == 0 else steps[frame.index - 1])


def resumed(make, networks, frames, steps, k: int) -> tuple[object, dict]:
    """A backend fed frames 0..k, saved, loaded into a new one and fed k+1..; and the state."""
    first = start(make(), networks)
    feed(first, frames[: k + 1], steps)
    state = round_trip(first.state_dict())
    second = start(make(), networks)
    second.load_state_dict(state)
    feed(second, frames[k + 1 :], steps)
    return second, state


def assert_same_results(expected, actual) -> None:
    for name in ("trajectory", "odometry_trajectory"):
        indices, poses = getattr(expected, name)()
        actual_indices, actual_poses = getattr(actual, name)()
        assert np.array_equal(indices, actual_indices) and np.array_equal(poses, actual_poses), name
    assert expected.summary() == actual.summary()


def assert_same_outputs(expected, actual, tmp_path) -> None:
    """loops.json (records and robust weights), the odometry trajectory and map.ply, byte for
    byte."""
    for name, backend in [("expected", expected), ("actual", actual)]:
        (tmp_path / name).mkdir()
        backend.write_outputs(tmp_path / name)
    for file in ("loops.json", "trajectory_odometry.txt", "map.ply"):
        assert (tmp_path / "expected" / file).read_bytes() == (
            tmp_path / "actual" / file
        ).read_bytes(), file


@pytest.fixture
def networks(loop_scene):
    return GroundTruthDepthNet(loop_scene), GroundTruthPoseNet(loop_scene)


@pytest.fixture
def steps(loop_scene):
    return noisy_steps(loop_scene.T_world_cam, seed=0)


def checkpoint_frame(case: str, first_loop: int, last_frame: int) -> int:
    """The last frame before the interruption, relative to the first accepted loop's frame."""
    return {
        "first_frame": 0,
        "before_first_loop": first_loop - 1,
        "at_first_loop": first_loop,
        "in_cooldown": first_loop + 1,
        "after_many_loops": (first_loop + last_frame) // 2,
        "last_frame": last_frame,
    }[case]


@pytest.fixture(scope="module")
def uninterrupted(loop_scene):
    """The gtsam backend fed the whole scene without interruption, once per optimizer (read
    only), with the same networks and odometry steps as the `networks` and `steps` fixtures."""
    runs = {}

    def run(optimizer: str):
        if optimizer not in runs:
            networks = GroundTruthDepthNet(loop_scene), GroundTruthPoseNet(loop_scene)
            backend = start(make_gtsam(optimizer), networks)
            feed(backend, loop_scene.frames, noisy_steps(loop_scene.T_world_cam, seed=0))
            runs[optimizer] = backend
        return runs[optimizer]

    return run


@pytest.mark.parametrize(
    "optimizer, case",
    [
        ("isam2", "first_frame"),
        ("isam2", "before_first_loop"),
        ("isam2", "at_first_loop"),
        ("isam2", "in_cooldown"),
        ("isam2", "after_many_loops"),
        ("isam2", "last_frame"),
        ("lm", "at_first_loop"),
        ("lm", "after_many_loops"),
    ],
)
def test_gtsam_backend_resumed_mid_scene_ends_bit_identical(
    loop_scene, networks, steps, uninterrupted, tmp_path, optimizer, case
):
    make = functools.partial(make_gtsam, optimizer)
    frames = loop_scene.frames
    expected = uninterrupted(optimizer)
    accepted = [r.key_later for r in expected.loops if r.accepted]
    assert len(accepted) >= 5 and any(not r.accepted for r in expected.loops)
    k = checkpoint_frame(case, accepted[0], len(frames) - 1)

    actual, state = resumed(make, networks, frames, steps, k)
    assert sum(r["reason"] == ACCEPTED for r in state["loops"]) == sum(a <= k for a in accepted)
    assert_same_results(expected, actual)
    assert [asdict(r) for r in actual.loops] == [asdict(r) for r in expected.loops]
    assert np.array_equal(actual.graph.loop_weights(), expected.graph.loop_weights())
    assert_same_outputs(expected, actual, tmp_path)


@pytest.mark.parametrize("k", [0, 40, 129])
def test_odometry_backend_resumed_mid_scene_ends_bit_identical(loop_scene, steps, tmp_path, k):
    frames, networks = loop_scene.frames, (None, None)
    expected = start(OdometryBackend(), networks)
    feed(expected, frames, steps)
    actual, _ = resumed(OdometryBackend, networks, frames, steps, k)
    assert_same_results(expected, actual)
    assert actual.write_outputs(tmp_path) == {}


@pytest.mark.parametrize("optimizer", ["isam2", "lm"])
def test_pose_graph_replays_its_operations(optimizer, caplog):
    """Loops and optimisations before the checkpoint, more of both after it."""
    rng = np.random.default_rng(0)
    step = [pose(rng.normal(0, 0.02, 3), rng.normal(0, 0.5, 3)) for _ in range(30)]
    graph, checkpoint = PoseGraph(optimizer=optimizer), None
    graph.add_first()
    for key in range(1, 30):
        graph.add_odometry(step[key])
        if key % 7 == 0:
            graph.add_loop(key - 6, key, pose(translation=(0.1, 0, 0.2)))
            graph.optimize()
        if key == 16:
            checkpoint = round_trip(graph.state_dict())
    resumed_graph = PoseGraph(optimizer=optimizer)
    with caplog.at_level(logging.WARNING):
        resumed_graph.load_state_dict(checkpoint)
    assert "differs" not in caplog.text
    for key in range(17, 30):
        resumed_graph.add_odometry(step[key])
        if key % 7 == 0:
            resumed_graph.add_loop(key - 6, key, pose(translation=(0.1, 0, 0.2)))
            resumed_graph.optimize()
    assert np.array_equal(resumed_graph.poses(), graph.poses())
    assert np.array_equal(resumed_graph.loop_weights(), graph.loop_weights())


def test_pose_graph_replay_that_misses_the_saved_estimate_is_logged(caplog):
    graph = PoseGraph()
    graph.add_first()
    graph.add_odometry(pose(translation=(0, 0, 1.0)))
    state = graph.state_dict()
    state["poses"] = state["poses"] + 1e-12
    with caplog.at_level(logging.WARNING, logger="continual_slam.slam.pose_graph"):
        PoseGraph().load_state_dict(state)
    assert "differs from the saved estimate" in caplog.text
    state["operations"].append(("rotate",))
    with pytest.raises(ValueError, match="unknown operation 'rotate'"):
        PoseGraph().load_state_dict(state)


def test_loop_detector_resumes_with_its_grown_memory_and_cooldown():
    """300 descriptors (the memory doubles past 256), the second half revisiting the first."""
    places = torch.nn.functional.normalize(
        torch.randn(150, 16, generator=torch.Generator().manual_seed(0)), dim=1
    )
    descriptors = torch.cat([places, places + 0.01])

    def detect(detector, rows):
        proposals = []
        for d in rows:
            candidate = detector.add(d)
            if candidate is not None and candidate.key_later % 2:
                detector.accepted(candidate)
            proposals.append(candidate)
        return proposals

    def make():
        return LoopDetector(
            similarity_threshold=0.95, exclude_recent=10, cooldown=5, search_every=1
        )

    expected = detect(make(), descriptors)
    first = make()
    before = detect(first, descriptors[:270])
    state = round_trip(first.state_dict())
    assert state["capacity"] == 512 and state["memory"].shape == (270, 16)
    second = make()
    second.load_state_dict(state)
    assert before + detect(second, descriptors[270:]) == expected
    proposed = [p.key_later for p in expected if p is not None]
    assert 40 <= len(proposed) < 150 and any(key > 270 for key in proposed)  # cooldowns ran


def gtsam_state(loop_scene, networks, steps, frames: int = 75) -> dict:
    backend = start(make_gtsam(), networks)
    feed(backend, loop_scene.frames[:frames], steps)
    return round_trip(backend.state_dict())


def load_into(backend, state, networks) -> None:
    start(backend, networks).load_state_dict(state)


def test_a_state_of_another_backend_is_refused(loop_scene, networks, steps):
    odometry = OdometryBackend()
    feed(odometry, loop_scene.frames[:3], steps)
    with pytest.raises(ValueError, match="'OdometryBackend', not of 'GtsamBackend'"):
        load_into(make_gtsam(), odometry.state_dict(), networks)
    with pytest.raises(ValueError, match="'GtsamBackend', not of 'OdometryBackend'"):
        load_into(OdometryBackend(), gtsam_state(loop_scene, networks, steps, 3), networks)
    with pytest.raises(ValueError, match="must be a dict"):
        load_into(OdometryBackend(), [], networks)


@pytest.mark.parametrize(
    "break_state, message",
    [
        (lambda s: s.pop("images"), r"missing keys \['images'\]"),
        (lambda s: s["graph"].pop("operations"), r"PoseGraph state: missing keys \['operations'\]"),
        (lambda s: s["detector"].pop("last_accepted"), r"missing keys \['last_accepted'\]"),
        (lambda s: s["dense_map"].pop("clouds"), r"DenseMap state: missing keys \['clouds'\]"),
        (lambda s: s.update(extra=1), r"unexpected keys \['extra'\]"),
        (lambda s: s["detector"].update(type="DenseMap"), "'DenseMap', not of 'LoopDetector'"),
        (lambda s: s["images"].pop(), "frames per part differ"),
        (lambda s: s["loops"][0].pop("reason"), "loop record in the state needs the fields"),
        (lambda s: s.update(odometry=torch.zeros(75, 3, 3)), r"\(N, 4, 4\)"),
    ],
)
def test_a_broken_state_is_refused_naming_what_is_wrong(
    loop_scene, networks, steps, break_state, message
):
    state = gtsam_state(loop_scene, networks, steps)
    break_state(state)
    with pytest.raises(ValueError, match=message):
        load_into(make_gtsam(), state, networks)


def test_a_state_saved_with_other_settings_is_refused(loop_scene, networks, steps):
    state = gtsam_state(loop_scene, networks, steps, 10)
    with pytest.raises(ValueError, match="optimizer 'isam2' != 'lm'"):
        load_into(make_gtsam(optimizer="lm"), state, networks)
    with pytest.raises(ValueError, match="similarity_threshold 0.9 != 0.8"):
        load_into(make_gtsam(similarity_threshold=0.8), state, networks)
