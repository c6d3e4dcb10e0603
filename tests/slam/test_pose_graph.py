"""The gtsam pose graph: drift removal by a loop edge, robust loops, edge direction."""

from __future__ import annotations

import numpy as np
import pytest
from tests.slam.support import ate_m, pose

from continual_slam.slam.pose_graph import PoseGraph

SIDE_STEPS = 10  # 1 m steps per side of a 10 m square


def square_ground_truth() -> tuple[np.ndarray, list[np.ndarray]]:
    """Poses (41, 4, 4) of a 10 m square driven in 1 m steps (turning about the camera's y axis
    at each corner) and the true steps; node 40 is back at node 0."""
    steps = []
    for _ in range(4):
        steps += [pose(translation=(0, 0, 1.0))] * (SIDE_STEPS - 1)
        steps.append(pose((0, np.pi / 2, 0), (0, 0, 1.0)))
    poses = [np.eye(4)]
    for step in steps:
        poses.append(poses[-1] @ step)
    return np.stack(poses), steps


def noisy(steps: list[np.ndarray], seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [s @ pose(rng.normal(0, 0.01, 3) + [0, 0.01, 0], rng.normal(0, 0.05, 3)) for s in steps]


def odometry_graph(steps: list[np.ndarray], **kwargs) -> PoseGraph:
    graph = PoseGraph(**kwargs)
    graph.add_first()
    for step in steps:
        graph.add_odometry(step)
    return graph


@pytest.mark.parametrize("optimizer", ["isam2", "lm"])
@pytest.mark.parametrize("seed", [0, 1])
def test_loop_edge_removes_most_of_the_square_drift(optimizer, seed):
    gt, steps = square_ground_truth()
    assert np.allclose(gt[-1], np.eye(4), atol=1e-9)
    graph = odometry_graph(noisy(steps, seed), optimizer=optimizer)
    drift_before = np.linalg.norm(graph.poses()[-1][:3, 3])
    ate_before = ate_m(gt, graph.poses())
    assert drift_before > 2.0  # the odometry alone does not close the square

    graph.add_loop(0, len(steps), np.eye(4))  # node 40 is where node 0 was
    graph.optimize()
    drift_after = np.linalg.norm(graph.poses()[-1][:3, 3])
    assert drift_after < drift_before / 10
    assert ate_m(gt, graph.poses()) < ate_before / 3
    assert graph.loop_weights() == pytest.approx([1.0])  # a consistent loop keeps its weight


def test_odometry_only_graph_is_the_chained_odometry():
    _, steps = square_ground_truth()
    steps = noisy(steps, 3)
    graph = odometry_graph(steps)
    chained = [np.eye(4)]
    for step in steps:
        chained.append(chained[-1] @ step)
    graph.optimize()
    np.testing.assert_allclose(graph.poses(), np.stack(chained), atol=1e-6)


def test_isam2_and_levenberg_marquardt_agree():
    _, steps = square_ground_truth()
    results = []
    for optimizer in ("isam2", "lm"):
        graph = odometry_graph(noisy(steps, 4), optimizer=optimizer, isam2_updates=10)
        graph.add_loop(0, len(steps), np.eye(4))
        graph.optimize()
        results.append(graph.poses())
    np.testing.assert_allclose(results[0][:, :3, 3], results[1][:, :3, 3], atol=1e-3)


@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_outlier_loop_edge_is_down_weighted_by_the_robust_kernel(kernel, seed):
    """Beside the true loop, node 20 (the opposite corner, 14 m away) is claimed to be at node 0.

    Huber bounds the outlier's pull (it still drags the estimate, less than a Gaussian edge);
    Cauchy all but ignores it. Either way its weight ends far below the true loop's."""
    gt, steps = square_ground_truth()
    errors, weights = {}, {}
    for name in (kernel, "none"):
        graph = odometry_graph(noisy(steps, seed), robust_kernel=name)
        graph.add_loop(0, len(steps), np.eye(4))  # the true loop
        graph.add_loop(0, 20, np.eye(4))  # the outlier
        graph.optimize()
        errors[name] = ate_m(gt, graph.poses())
        weights[name] = graph.loop_weights()
    true_weight, outlier_weight = weights[kernel]
    assert outlier_weight < 0.1
    assert outlier_weight < true_weight / 5
    assert weights["none"].tolist() == [1.0, 1.0]
    assert errors[kernel] < 0.5 * errors["none"]


def test_loop_edge_enters_with_the_measured_direction():
    """A loop T_0_1 (node 1's camera in node 0's frame) against an uninformative odometry edge:
    the optimised relative pose is T_0_1 itself, not its inverse."""
    T_0_1 = pose((0.0, 0.4, 0.1), (2.0, -0.3, 5.0))
    graph = PoseGraph(odometry_sigmas=[10.0] * 6, loop_sigmas=[1e-3] * 6, robust_kernel="none")
    graph.add_first()
    graph.add_odometry(np.eye(4))
    graph.add_loop(0, 1, T_0_1)
    graph.optimize()
    X0, X1 = graph.poses()
    relative = np.linalg.inv(X0) @ X1
    np.testing.assert_allclose(relative, T_0_1, atol=1e-3)
    assert np.linalg.norm(relative[:3, 3] - np.linalg.inv(T_0_1)[:3, 3]) > 1.0


def test_odometry_edge_direction_is_prev_to_cur():
    T_prev_cur = pose((0.0, 0.2, 0.0), (0.5, 0.0, 2.0))
    graph = PoseGraph()
    graph.add_first()
    graph.add_odometry(T_prev_cur)
    graph.optimize()
    np.testing.assert_allclose(graph.poses()[1], T_prev_cur, atol=1e-6)


def test_bad_edges_and_settings_are_refused():
    graph = odometry_graph([pose(translation=(0, 0, 1.0))] * 3)
    nan_pose = np.full((4, 4), np.nan)
    with pytest.raises(ValueError, match="finite"):
        graph.add_loop(0, 3, nan_pose)
    with pytest.raises(ValueError, match="finite"):
        graph.add_odometry(nan_pose)
    with pytest.raises(ValueError, match="earlier < later"):
        graph.add_loop(2, 1, np.eye(4))
    with pytest.raises(ValueError, match="earlier < later"):
        graph.add_loop(0, 4, np.eye(4))
    assert graph.num_loops == 0 and len(graph) == 4
    graph.optimize()
    assert np.all(np.isfinite(graph.poses()))
    with pytest.raises(ValueError, match="first node"):
        graph.add_first()
    with pytest.raises(ValueError, match="optimizer"):
        PoseGraph(optimizer="gauss")
    with pytest.raises(ValueError, match="robust_kernel"):
        PoseGraph(robust_kernel="tukeyish")
    with pytest.raises(ValueError, match="6 positive"):
        PoseGraph(loop_sigmas=[0.1] * 5)
    with pytest.raises(ValueError, match="add the first node"):
        PoseGraph().add_odometry(np.eye(4))
