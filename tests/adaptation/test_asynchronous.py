"""The asynchronous mode: poses from a snapshot at once, updates behind them, the lag bounded."""

import threading
import time

import numpy as np
import pytest
import torch
from tests.testing.engine import make_strategy, parameters_of, run_scene, tiny_scene

from continual_slam.adaptation.asynchronous import PoseSnapshot, UpdateWorker
from continual_slam.adaptation.options import AsynchronousOptions
from continual_slam.adaptation.scene import NumericalFaultError
from continual_slam.networks import PoseNet


def test_a_newer_job_replaces_the_pending_one():
    worker = UpdateWorker()
    release = threading.Event()
    ran: list[str] = []
    worker.submit(lambda: (release.wait(), ran.append("first")))
    time.sleep(0.05)  # the first job is running
    worker.submit(lambda: ran.append("second"))
    worker.submit(lambda: ran.append("third"))  # replaces "second", which never runs
    release.set()
    worker.drain()
    worker.close()
    assert ran == ["first", "third"]


def test_an_error_in_a_job_is_raised_in_the_submitting_thread():
    worker = UpdateWorker()

    def failing() -> None:
        raise RuntimeError("update failed")

    worker.submit(failing)
    with pytest.raises(RuntimeError, match="update failed"):
        worker.drain()
    worker.close()


def test_the_snapshot_is_a_copy_that_refresh_updates():
    torch.manual_seed(0)
    pose_net = PoseNet().eval()  # as the learners always are
    snapshot = PoseSnapshot(pose_net, frame_number=2)
    images = torch.rand(2, 1, 3, 32, 64)
    before, _ = snapshot.predict(images[0], images[1])
    with torch.no_grad():
        for parameter in pose_net.decoder.parameters():
            parameter.add_(0.01)
    unchanged, number = snapshot.predict(images[0], images[1])
    assert number == 2 and np.array_equal(before, unchanged)  # the copy does not follow
    snapshot.refresh(pose_net, frame_number=5)
    after, number = snapshot.predict(images[0], images[1])
    assert number == 5 and not np.allclose(before, after)
    with torch.no_grad():
        expected = torch.linalg.inv(pose_net(images[0], images[1]).T_later_earlier[0]).double()
    np.testing.assert_array_equal(after, expected.numpy())


def test_lag_one_adapts_on_every_triplet_exactly_as_the_synchronous_step():
    """With max_lag_frames=1 each pose waits for the previous frame's updates, so every triplet
    is adapted on in order: the final weights are the synchronous run's bit for bit."""
    sync_strategy = make_strategy("dual")
    sync_module = run_scene(
        sync_strategy, tiny_scene(num_frames=7), update_cycles=2, min_distance_m=0.0
    )
    async_strategy = make_strategy("dual")
    module = run_scene(
        async_strategy,
        tiny_scene(num_frames=7),
        update_cycles=2,
        min_distance_m=0.0,
        asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=1, realtime=False),
    )
    assert module.pose_lags_frames == [1] * 5  # frames 3..7 of 7
    summary = module.async_summary()
    assert summary["frames_adapted"] == 5 and summary["frames_not_adapted"] == 0
    for name in ("expert", "generalizer"):
        expected = parameters_of(sync_strategy.learners[name])
        actual = parameters_of(async_strategy.learners[name])
        assert all(torch.equal(expected[k], actual[k]) for k in expected), name
    assert len(async_strategy.buffer) == len(sync_strategy.buffer) == 5
    _, poses = module.slam.trajectory()
    assert len(poses) == 7 and np.isfinite(poses).all()
    # the worker's late losses and depths reached the rows of the frames they belong to
    adapted = [(r.losses, r.median_depth_m) for r in module.frame_records]
    assert adapted == [(r.losses, r.median_depth_m) for r in sync_module.frame_records]
    assert [bool(losses) for losses, _ in adapted] == [False, False] + [True] * 5


def test_without_pacing_the_odometry_runs_ahead_within_the_bound():
    max_lag = 3
    module = run_scene(
        make_strategy("expert"),
        tiny_scene(num_frames=14),
        update_cycles=3,
        min_distance_m=0.0,
        asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=max_lag, realtime=False),
    )
    lags = module.pose_lags_frames
    assert len(lags) == 12 and all(1 <= lag <= max_lag for lag in lags)
    assert max(lags) > 1  # the camera did not wait for every update
    summary = module.async_summary()
    assert summary["pose_lag_frames_max"] == max(lags) <= max_lag
    assert summary["frames_adapted"] + summary["frames_not_adapted"] == 12
    assert summary["frames_adapted"] >= 12 // max_lag
    _, poses = module.slam.trajectory()
    assert len(poses) == 14 and np.isfinite(poses).all()


def test_realtime_pacing_feeds_frames_at_their_timestamps():
    scene = tiny_scene(num_frames=6)  # 10 Hz: 0.5 s from the first frame to the last
    started = time.perf_counter()
    module = run_scene(
        make_strategy("expert"),
        scene,
        update_cycles=1,
        min_distance_m=0.0,
        asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=5, realtime=True),
    )
    assert time.perf_counter() - started >= scene.times_s[-1] - scene.times_s[0]
    assert module.async_summary()["pose_latency_s_median"] >= 0.0


def test_a_numerical_fault_in_the_worker_stops_the_scene():
    strategy = make_strategy("expert")
    strategy.extra_loss = lambda learner, batch, prediction: torch.tensor(float("nan"))
    with pytest.raises(NumericalFaultError, match="2 updates in a row"):
        run_scene(
            strategy,
            tiny_scene(num_frames=8),
            update_cycles=2,
            min_distance_m=0.0,
            max_consecutive_faults=2,
            asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=1, realtime=False),
        )


def test_the_lag_bound_must_be_at_least_one_frame():
    with pytest.raises(ValueError, match="max_lag_frames"):
        AsynchronousOptions(enabled=True, max_lag_frames=0)
