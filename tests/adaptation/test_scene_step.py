"""The plain per-frame step: what each step() answers, at a cost that does not grow with the
scene (it never asks the backend for a whole trajectory)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.slam import OdometryBackend


class _NoWholeTrajectories(OdometryBackend):
    """An odometry backend that refuses to hand out its trajectory while the scene runs."""

    running = True

    def trajectory(self):
        if self.running:
            raise AssertionError("step() asked for the whole trajectory")
        return super().trajectory()

    def odometry_trajectory(self):
        return self.trajectory()


class _SlowFrames:
    """A toy scene whose third frame repeats the second 10 ms later (skipped: under
    min_distance)."""

    def __init__(self) -> None:
        self.scene = tiny_scene(num_frames=6)
        self.scene_name, self.environment = self.scene.scene_name, self.scene.environment

    def __len__(self) -> int:
        return len(self.scene)

    def __getitem__(self, index: int):
        frame = self.scene[index]
        if index == 2:
            second = self.scene[1]
            return replace(second, index=2, timestamp_s=second.timestamp_s + 0.01)
        return frame


def test_each_step_answers_the_pose_the_motion_and_the_depth_without_the_whole_trajectory():
    slam = _NoWholeTrajectories()
    outcomes = []
    adaptation = run_scene(
        make_strategy("expert"),
        _SlowFrames(),
        update_cycles=1,
        slam=slam,
        observers=[lambda adaptation, outcome: outcomes.append(outcome)],
    )
    slam.running = False
    assert [o.frame_index for o in outcomes] == list(range(6))
    assert [o.used for o in outcomes] == [True, True, False, True, True, True]
    assert outcomes[2].skip_reason == "min_distance" and outcomes[2].T_world_cam is None
    assert [o.adapted for o in outcomes] == [False, False, False, True, True, True]
    used = [o for o in outcomes if o.used]
    np.testing.assert_array_equal(used[0].T_world_cam, np.eye(4))
    assert used[0].T_prev_cur is None
    for previous, current in zip(used, used[1:], strict=False):
        np.testing.assert_allclose(
            current.T_world_cam, previous.T_world_cam @ current.T_prev_cur, rtol=0, atol=1e-12
        )
    _, T_world_cam = slam.trajectory()
    np.testing.assert_array_equal(np.stack([o.T_world_cam for o in used]), T_world_cam)
    # the depth of each adapted triplet's target, frame t-1 among the used frames
    assert [o.depth[0] for o in outcomes if o.adapted] == [1, 3, 4]
    assert all(o.depth[1].shape == (32, 64) and bool((o.depth[1] > 0).all()) for o in used[2:])
    assert all(o.seconds > 0 for o in used) and outcomes[2].seconds == 0.0
    assert adaptation.frames_used == 5 and not any(o.loop_closed for o in outcomes)


def test_a_step_trains_with_gradients_whatever_the_callers_grad_mode():
    strategy = make_strategy("expert")
    before = strategy.odometry_learner().pose_net.decoder.state_dict()
    before = {k: v.clone() for k, v in before.items()}
    with torch.no_grad():
        run_scene(strategy, tiny_scene(num_frames=4), update_cycles=1)
        assert not torch.is_grad_enabled()
    after = strategy.odometry_learner().pose_net.decoder.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)
