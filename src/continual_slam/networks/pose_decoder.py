"""Monodepth2 pose decoder: encoder features -> axis-angle and translation."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn


class PoseDecoder(nn.Module):
    """Squeeze, two 3x3 convs, 1x1 to 6 values per frame, spatial mean, times 0.01.

    The 0.01 keeps the motion of a randomly initialised network small, so training starts near
    the identity. Submodule names follow CL-SLAM: squeeze, pose_0, pose_1, pose_2.
    """

    def __init__(
        self,
        encoder_channels_last: int = 512,
        num_input_features: int = 1,
        num_frames_to_predict: int = 1,
    ) -> None:
        super().__init__()
        self.num_input_features = num_input_features
        self.num_frames_to_predict = num_frames_to_predict
        self.squeeze = nn.Conv2d(encoder_channels_last, 256, kernel_size=1)
        self.pose_0 = nn.Conv2d(num_input_features * 256, 256, kernel_size=3, padding=1)
        self.pose_1 = nn.Conv2d(256, 256, kernel_size=3, padding=1)
        self.pose_2 = nn.Conv2d(256, 6 * num_frames_to_predict, kernel_size=1)
        self.relu = nn.ReLU()

    def forward(self, last_features: Tensor | Sequence[Tensor]) -> tuple[Tensor, Tensor]:
        """Coarsest encoder map (B, C, h, w), or a sequence of ``num_input_features`` of them
        -> (axis_angle, translation), each (B, 3), or (B, F, 3) when predicting F > 1 frames."""
        maps = [last_features] if isinstance(last_features, Tensor) else list(last_features)
        if len(maps) != self.num_input_features:
            raise ValueError(f"expected {self.num_input_features} feature maps, got {len(maps)}")
        x = torch.cat([self.relu(self.squeeze(m)) for m in maps], dim=1)
        x = self.relu(self.pose_0(x))
        x = self.relu(self.pose_1(x))
        x = self.pose_2(x).mean(dim=(2, 3))
        out = 0.01 * x.view(-1, self.num_frames_to_predict, 6)
        if self.num_frames_to_predict == 1:
            out = out[:, 0]
        return out[..., :3], out[..., 3:]
