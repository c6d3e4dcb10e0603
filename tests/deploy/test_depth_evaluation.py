"""Depth scored against the scenes' ground truth: per frame as predicted, and the accuracy
matrix over held-out frames after each scene (summary.json, resumed with the run)."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.buffers import UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.deploy.depth_evaluation import (
    DepthEvaluation,
    load_heldout_frames,
    scene_depth_scorer,
)
from continual_slam.deploy.stream import Deployment, cpu_trainer, run_stream
from continual_slam.evaluation.depth_metrics import score_depth
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.slam import OdometryBackend
from continual_slam.strategies import DualNetworkStrategy

SETTINGS = DepthEvaluation()


def test_the_exact_depth_scores_perfectly_and_a_scene_without_depth_is_not_scored():
    scene = tiny_scene()
    score = scene_depth_scorer(scene, SETTINGS)(2, scene.depth_m(2)[0])
    assert score.metric["abs_rel"] == 0.0 and score.metric["a1"] == 1.0
    assert score.scale_factor == pytest.approx(1.0)

    class NoDepth:
        pass

    assert scene_depth_scorer(NoDepth(), SETTINGS) is None


@pytest.mark.parametrize("strategy", ["dual", "fixed"])
def test_each_adapted_frame_scores_the_depth_of_its_triplets_target(strategy):
    scene = tiny_scene(num_frames=5)
    module = run_scene(
        make_strategy(strategy), scene, depth_scorer=scene_depth_scorer(scene, SETTINGS)
    )
    used = [r.frame_index for r in module.frame_records if r.used]
    scored = [r for r in module.frame_records if r.depth_score is not None]
    # frames 2.. complete a triplet; each scores its target, the frame before it
    assert [r.frame_index for r in scored] == used[2:]
    if strategy == "dual":  # the online learner's last pass, as the record's median depth
        index, depth = module.last_depth
        assert index == used[-2]
        expected = score_depth(depth, scene.depth_m(index))
        assert scored[-1].depth_score == expected
    else:  # nothing adapts: the depth is predicted for the score alone, of frame t-1
        depth_net = module.strategy.odometry_learner().depth_net
        with torch.no_grad():
            depth = depth_net(scene[used[-2]].image[None]).depth[0, 0]
        expected = score_depth(depth, scene.depth_m(used[-2]))
        assert scored[-1].depth_score.metric == pytest.approx(expected.metric)


def test_held_out_frames_are_evenly_spaced_and_need_depth():
    scene = tiny_scene(num_frames=7)
    (frames,) = load_heldout_frames([scene], 3)
    assert frames.environment == scene.environment
    np.testing.assert_array_equal(frames.depths_m[1].numpy(), scene.depth_m(3).numpy())
    with pytest.raises(ValueError, match="two held-out scenes"):
        load_heldout_frames([scene, tiny_scene(seed=1)], 3)


def _deployment(output_dir) -> Deployment:
    torch.manual_seed(0)
    strategy = DualNetworkStrategy(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4),
        buffer=UnboundedBuffer(seed=0),
    )
    return Deployment(
        strategy,
        SelfSupervisedLoss(automask=False),
        OdometryBackend(),
        AdaptationOptions(update_cycles=1),
        trainer=cpu_trainer(output_dir, [], progress_bar=False),
        figures=False,
        depth=DepthEvaluation(heldout_frames=2),
    )


def test_the_accuracy_matrix_gets_a_row_per_scene_and_survives_a_resume(tmp_path):
    scenes = [
        ToyScene(num_frames=4, height=32, width=64, seed=s, environment=f"env{s}") for s in (0, 1)
    ]
    heldout = [
        ToyScene(num_frames=4, height=32, width=64, seed=9 + s, environment=f"env{s}")
        for s in (0, 1)
    ]
    run_stream(_deployment(tmp_path), scenes[:1], tmp_path, heldout_scenes=heldout)
    first = json.loads((tmp_path / "summary.json").read_text())["depth_forgetting"]
    assert [row["after"] for row in first["rows"]] == ["start", "00_env0_toy_00"]
    # a second call continues the run folder with the next scene: the rows so far stay
    run_stream(_deployment(tmp_path), scenes, tmp_path, heldout_scenes=heldout)
    report = json.loads((tmp_path / "summary.json").read_text())["depth_forgetting"]
    assert report["rows"][:2] == first["rows"]
    assert [row["trained"] for row in report["rows"]] == [[], ["env0"], ["env1"]]
    assert report["environments"] == ["env0", "env1"]
    assert set(report["learners"]) == {"generalizer", "expert"}
    abs_rel = report["learners"]["generalizer"]["abs_rel"]
    assert np.array(abs_rel["matrix"]).shape == (3, 2)
    # env0: last trained at row 1, scored at the last row 2
    matrix = np.array(abs_rel["matrix"])
    assert abs_rel["bwt"] == pytest.approx(matrix[2, 0] - matrix[1, 0])
    assert abs_rel["fwt"] == pytest.approx(matrix[1, 1] - matrix[0, 1])
    # the start row scores the networks before any update: expert and generalizer agree
    start = report["rows"][0]["scores"]
    assert start["expert"] == start["generalizer"]
    metrics = json.loads((tmp_path / "scenes" / "01_env1_toy_01" / "metrics.json").read_text())
    assert metrics["depth_frames_scored"] == 2 and metrics["depth_abs_rel"] > 0
