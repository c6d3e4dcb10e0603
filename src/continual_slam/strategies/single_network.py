"""One-network baselines of the paper: B_expert, B_general, B_fixed."""

from __future__ import annotations

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.strategies.base import ContinualStrategy


class _SingleNetworkStrategy(ContinualStrategy):
    """One learner named `network`, which also gives the odometry."""

    adapts: bool = True

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        return {"network": self.make_learner("network", depth_net, pose_net, adapts=self.adapts)}

    def odometry_learner(self) -> Learner:
        return self.learners["network"]


@STRATEGIES.register("expert")
class ExpertStrategy(_SingleNetworkStrategy):
    """B_expert (after Li et al.): adapts on online data only; weights carry over between scenes."""


@STRATEGIES.register("general")
class GeneralStrategy(_SingleNetworkStrategy):
    """B_general (after CoMoDA): adapts on online data plus one replayed triplet per earlier
    environment, and produces the odometry itself."""

    uses_replay = True

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        return self.replay_batch(online)

    def after_frame(self, online: Triplet) -> None:
        self.add_to_buffer(online)


@STRATEGIES.register("fixed")
class FixedStrategy(_SingleNetworkStrategy):
    """B_fixed: the pre-trained weights, never adapted."""

    adapts = False
