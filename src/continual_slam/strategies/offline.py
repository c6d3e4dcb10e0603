"""B_offline (paper, supplementary material): no online adaptation, offline training per scene.

Initialised like CL-SLAM, it drives each scene with fixed weights while collecting every triplet
into the replay buffer; after the scene it trains offline on the buffer (all environments seen so
far, the new one included), "data collection followed by offline training with a replay buffer
for every new environment". The offline phase is a plain loop inside `on_scene_end`: it is a
separate training phase after deployment, not part of the per-frame online loop.
"""

from __future__ import annotations

import torch

from continual_slam.data.resize import resize_triplet
from continual_slam.data.types import collate_triplets
from continual_slam.learning import Learner, forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.registry import STRATEGIES
from continual_slam.strategies.base import ContinualStrategy, SceneInfo


@STRATEGIES.register("offline")
class OfflineStrategy(ContinualStrategy):
    """Fixed weights during a scene; `offline_steps` updates on replayed batches after it, on
    `loss` (the run gives the online updates' loss, as to every component that takes one)."""

    uses_replay = True

    def __init__(
        self,
        *args,
        loss: SelfSupervisedLoss,
        offline_steps: int = 200,
        offline_batch_size: int = 4,
        seed: int = 0,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        if offline_steps < 0 or offline_batch_size < 1:
            raise ValueError("offline_steps must be >= 0 and offline_batch_size >= 1")
        self.loss = loss
        self.offline_steps = offline_steps
        self.offline_batch_size = offline_batch_size
        self.seed = seed

    def build_learners(self, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Learner]:
        return {"network": self.make_learner("network", depth_net, pose_net)}

    def odometry_learner(self) -> Learner:
        return self.learners["network"]

    def updating_learners(self) -> list[Learner]:
        return []  # nothing adapts while the robot drives

    def after_frame(self, online) -> None:
        self.add_to_buffer(online)

    def on_scene_end(self, scene: SceneInfo) -> None:
        if self.buffer is not None and len(self.buffer) and self.offline_steps:
            self._train_offline(scene)
        super().on_scene_end(scene)

    def _train_offline(self, scene: SceneInfo) -> None:
        learner = self.learners["network"]
        device = next(learner.parameters()).device
        # seeded per scene, so a run resumed from a saved state repeats the same phase
        noise = torch.Generator().manual_seed(self.seed + scene.index)
        for _ in range(self.offline_steps):
            samples = [s.to_triplet() for s in self.buffer.sample(self.offline_batch_size)]
            height, width = samples[0].target.shape[-2:]
            batch = collate_triplets([resize_triplet(t, height, width) for t in samples]).to(device)
            prediction = forward_triplet(
                learner.depth_net, learner.pose_net, self.loss, batch, noise
            )
            learner.optimizer.zero_grad(set_to_none=True)
            prediction.terms.total.backward()
            learner.optimizer.step()
