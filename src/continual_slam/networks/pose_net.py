"""Pose network: two-frame ResNet-18 encoder + Monodepth2 pose decoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor, nn

from continual_slam.geometry import pose_vector_to_transform
from continual_slam.networks.pose_decoder import PoseDecoder
from continual_slam.networks.precision import at_least_float32
from continual_slam.networks.resnet_encoder import ResNetEncoder


@dataclass
class PoseOutput:
    """axis_angle (B, 3) in radians, translation (B, 3) in depth units, and their transform
    T_later_earlier (B, 4, 4) mapping points from the earlier camera frame into the later one."""

    axis_angle: Tensor
    translation: Tensor
    T_later_earlier: Tensor


class PoseNet(nn.Module):
    """Relative camera motion between two RGB frames in [0, 1], each (B, 3, H, W).

    The frames are stacked in temporal order (earlier, later), as in Monodepth2; the transform
    for the reverse direction is the inverse of ``T_later_earlier``.
    """

    def __init__(self, encoder_weights_path: str | Path | None = None) -> None:
        super().__init__()
        self.encoder = ResNetEncoder(num_input_images=2, weights_path=encoder_weights_path)
        self.decoder = PoseDecoder(self.encoder.num_channels[-1])

    def encode(self, image_earlier: Tensor, image_later: Tensor) -> list[Tensor]:
        """Two (B, 3, H, W) frames -> five encoder feature maps of the stacked pair."""
        return self.encoder(torch.cat([image_earlier, image_later], dim=1))

    def decode(self, features: list[Tensor]) -> PoseOutput:
        """Encoder feature maps of the pair -> PoseOutput; only the coarsest (last) is read.
        Under autocast the decoder runs in its lower precision; the outputs and the transform
        are float32 (float64 for a network in float64)."""
        axis_angle, translation = (at_least_float32(o) for o in self.decoder(features[-1]))
        with torch.autocast(axis_angle.device.type, enabled=False):
            T_later_earlier = pose_vector_to_transform(axis_angle, translation)
        return PoseOutput(axis_angle, translation, T_later_earlier)

    def forward(self, image_earlier: Tensor, image_later: Tensor) -> PoseOutput:
        return self.decode(self.encode(image_earlier, image_later))
