"""Learning without forgetting (after Li and Hoiem 2016) by distillation from scene-start weights.

One network adapts on online data only. At each scene start a frozen teacher copy of its weights
is taken, and every update adds
    L_lwf = w * (|D_s - D_t|_1 + |t_s - t_t|_1 + |r_s - r_t|_1),
mean absolute differences between the student's and the teacher's scale-0 disparity D, pose
translations t and axis-angles r (both pairs of the triplet) on the same batch. The teacher is a
function of the weights at scene start, which `state_dict` carries, so it adds no state of its
own: a strategy loaded from a state rebuilds the identical teacher when the next scene starts.
"""

from __future__ import annotations

from continual_slam.data.types import Triplet
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.strategies import ContinualStrategy, SceneInfo
from continual_slam.strategies.addons.outputs import FrozenTeacher, distillation_l1
from torch import Tensor


class LwfStrategy(ContinualStrategy):
    """One network, distilled towards a frozen copy of itself taken at scene start."""

    def __init__(self, *args, distillation_weight: float = 1.0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if distillation_weight < 0:
            raise ValueError(f"distillation_weight must be >= 0, got {distillation_weight}")
        self.distillation_weight = distillation_weight
        self.teacher: FrozenTeacher | None = None

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        return {"network": self.make_learner("network", depth_net, pose_net)}

    def odometry_learner(self) -> Learner:
        return self.learners["network"]

    def on_scene_start(self, scene: SceneInfo) -> None:
        super().on_scene_start(scene)
        self.teacher = FrozenTeacher(self.learners["network"])

    def scene_state_dict(self) -> dict:
        return {**super().scene_state_dict(), "teacher": self.teacher.state_dict()}

    def load_scene_state_dict(self, state: dict) -> None:
        super().load_scene_state_dict(state)
        self.teacher = FrozenTeacher(self.learners["network"], state["teacher"])

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        if self.teacher is None:
            raise RuntimeError("LwfStrategy.extra_loss runs inside a scene (after on_scene_start)")
        if self.distillation_weight == 0:
            return prediction.terms.total.new_zeros(())
        return self.distillation_weight * distillation_l1(prediction, self.teacher.outputs(batch))

    def on_scene_end(self, scene: SceneInfo) -> None:
        self.teacher = None
        super().on_scene_end(scene)
