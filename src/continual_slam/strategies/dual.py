"""CL-SLAM's dual network: a myopic expert for odometry and a replaying generalizer for memory."""

from __future__ import annotations

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, clone_networks
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.strategies.base import ContinualStrategy, SceneInfo


@STRATEGIES.register("dual")
class DualNetworkStrategy(ContinualStrategy):
    """CL-SLAM (paper, section 4, "Online Adaptation").

    Scene start: the expert takes the generalizer's weights theta_{i-1} (fresh optimiser state).
    Each frame: the expert adapts on the online triplet alone and gives the odometry; the
    generalizer adapts on the online triplet plus one replayed triplet of every earlier environment
    except the current one; then the online triplet enters the buffer. Scene end: the generalizer's
    weights are theta_i (they persist in the state), the expert's are discarded at the next start.
    """

    uses_replay = True

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        # frozen encoders never change: the expert uses the generalizer's
        expert_depth, expert_pose = clone_networks(
            depth_net, pose_net, share_encoders=self.freeze_encoders
        )
        return {
            "generalizer": self.make_learner("generalizer", depth_net, pose_net),
            "expert": self.make_learner("expert", expert_depth, expert_pose),
        }

    def odometry_learner(self) -> Learner:
        return self.learners["expert"]

    def on_scene_start(self, scene: SceneInfo) -> None:
        super().on_scene_start(scene)
        self.learners["expert"].copy_weights_from(self.learners["generalizer"])

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        if learner is self.learners["generalizer"]:
            return self.replay_batch(online)
        return batch

    def after_frame(self, online: Triplet) -> None:
        self.add_to_buffer(online)
