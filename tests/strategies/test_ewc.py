import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.data.triplets import SceneTriplets
from continual_slam.strategies.addons.base import trainable_parameters


def test_ewc_estimates_fisher_at_scene_end_and_penalises_moving_away():
    strategy = make_strategy("ewc")
    ewc = strategy.addons["network"]["ewc"]
    assert not ewc.importance
    run_scene(strategy, tiny_scene(seed=1))
    learner = strategy.learners["network"]
    trainable = trainable_parameters(learner)
    assert set(ewc.importance) == set(trainable)
    assert all((f >= 0).all() for f in ewc.importance.values())
    assert sum(float(f.sum()) for f in ewc.importance.values()) > 0
    triplet = SceneTriplets([tiny_scene(seed=2)])[0]
    from continual_slam.learning import forward_triplet
    from continual_slam.losses import SelfSupervisedLoss

    prediction = forward_triplet(learner.depth_net, learner.pose_net, SelfSupervisedLoss(), triplet)
    assert float(ewc.extra_loss(learner, triplet, prediction)) == 0.0  # at the anchor
    with torch.no_grad():
        for parameter in trainable.values():
            parameter.add_(0.01)
    assert float(ewc.extra_loss(learner, triplet, prediction)) > 0.0
