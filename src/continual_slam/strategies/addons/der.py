"""DER++-style replay (Buzzega et al. 2020): stored samples carry the outputs they had then.

Dark experience replay keeps, with every stored sample, the network's outputs at storage time
and, when the sample is replayed, penalises their drift next to the sample's own loss. Here the
outputs are the scale-0 disparity D and the two poses' translations t and axis-angles r of the
learner on the online triplet (from its last update cycle of the frame), stored in the add-on's
own replay buffer (its byte budget counts them). Each frame, `replay_samples` stored samples
(any environment, the current one included, as in DER++) are resized to the online images and
appended to the learner's batch, so the self-supervised loss covers them (DER++'s second term),
and
    L_der = alpha * (mse(D, D_stored) + mse(t, t_stored) + mse(r, r_stored))
is added over them (its first term). The add-on works on any learner, with or without the
strategy's own replay.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from continual_slam.buffers import ReplayBuffer, ReplaySample
from continual_slam.buffers.storage import MemoryStorage
from continual_slam.data.resize import resize_triplet
from continual_slam.data.types import Triplet, collate_triplets
from continual_slam.learning import Learner, TripletPrediction
from continual_slam.registry import ADDONS
from continual_slam.strategies.addons.base import StrategyAddon
from continual_slam.strategies.addons.outputs import NetworkOutputs, network_outputs

OUTPUT_NAMES = ("disparity", "translation", "axis_angle")


def _resize_disparity(disparity: Tensor, height: int, width: int) -> Tensor:
    if disparity.shape[-2:] == (height, width):
        return disparity
    return F.interpolate(disparity, size=(height, width), mode="bilinear", align_corners=False)


@ADDONS.register("der")
class DerAddon(StrategyAddon):
    """DER++ (Buzzega et al. 2020): replayed samples pulled towards their stored outputs.
    buffer: the add-on's own replay buffer (in memory); alpha: the drift penalty's weight;
    replay_samples: stored samples added to each frame's batch."""

    batch_role = "appends"

    def __init__(self, buffer: ReplayBuffer, alpha: float = 0.3, replay_samples: int = 1) -> None:
        if alpha < 0 or replay_samples < 1:
            raise ValueError("alpha must be >= 0 and replay_samples >= 1")
        if not isinstance(buffer.storage, MemoryStorage):
            raise ValueError("der: its replay buffer must keep its samples in memory")
        self.buffer = buffer
        self.alpha = alpha
        self.replay_samples = replay_samples
        self._replayed: tuple[int, NetworkOutputs] | None = None  # (first index, stored outputs)
        self._online_outputs: NetworkOutputs | None = None

    def prepare_batch(self, learner: Learner, batch: Triplet, online: Triplet) -> Triplet:
        self._replayed, self._online_outputs = None, None
        if not len(self.buffer):
            return batch
        height, width = online.target.shape[-2:]
        samples = self.buffer.sample(self.replay_samples)
        device = online.target.device
        replayed = [resize_triplet(s.to_triplet(), height, width).to(device) for s in samples]
        stored = tuple(
            torch.cat([self._stored(s, name, height, width) for s in samples]).to(device)
            for name in OUTPUT_NAMES
        )
        self._replayed = (batch.batch_size, stored)
        return collate_triplets([batch, *replayed])

    def extra_loss(self, learner: Learner, batch: Triplet, prediction: TripletPrediction) -> Tensor:
        outputs = network_outputs(
            prediction.depth, prediction.pose_earlier_target, prediction.pose_target_later
        )
        self._online_outputs = tuple(output[:1].detach() for output in outputs)
        if self._replayed is None or self.alpha == 0:
            return prediction.terms.total.new_zeros(())
        first, stored = self._replayed
        drift = [F.mse_loss(o[first:], s) for o, s in zip(outputs, stored, strict=True)]
        return self.alpha * torch.stack(drift).sum()

    def after_frame(self, learner: Learner, online: Triplet) -> None:
        outputs = self._online_outputs
        self._replayed, self._online_outputs = None, None
        if outputs is None or not all(torch.isfinite(o).all() for o in outputs):
            return  # the learner did not update on this frame, or its last pass faulted
        sample = ReplaySample.from_triplet(online, self.scene.environment)
        sample.outputs = {
            name: output[0].cpu().float().numpy()
            for name, output in zip(OUTPUT_NAMES, outputs, strict=True)
        }
        self.buffer.add(sample)

    @staticmethod
    def _stored(sample: ReplaySample, name: str, height: int, width: int) -> Tensor:
        """(1, ...) the sample's stored output `name`, the disparity at (height, width)."""
        value = torch.from_numpy(np.asarray(sample.outputs[name]))[None]
        return _resize_disparity(value, height, width) if name == "disparity" else value

    def state_dict(self) -> dict:
        return {"buffer": self.buffer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.buffer.load_state_dict(state["buffer"])
