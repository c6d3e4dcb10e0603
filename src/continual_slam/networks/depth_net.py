"""Depth network: ResNet-18 encoder + Monodepth2 depth decoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from torch import Tensor, nn

from continual_slam.geometry import disparity_to_depth
from continual_slam.networks.depth_decoder import DepthDecoder
from continual_slam.networks.precision import at_least_float32
from continual_slam.networks.resnet_encoder import ResNetEncoder


@dataclass
class DepthOutput:
    """disparities: num_scales tensors (B, 1, H_s, W_s) in (0, 1), scale 0 (full size) first.
    depth: (B, 1, H, W) in metres, from the scale-0 disparity."""

    disparities: list[Tensor]
    depth: Tensor


class DepthNet(nn.Module):
    """Monocular depth from one RGB image in [0, 1], (B, 3, H, W), of any size (H and W need not
    be multiples of 32).

    ``encode`` and ``decode`` are exposed separately so that features of a frozen encoder can
    be computed once and reused across update cycles.
    """

    def __init__(
        self,
        num_scales: int = 4,
        min_depth: float = 0.1,
        max_depth: float | None = None,
        encoder_weights_path: str | Path | None = None,
    ) -> None:
        super().__init__()
        self.min_depth = min_depth
        self.max_depth = max_depth
        self.encoder = ResNetEncoder(num_input_images=1, weights_path=encoder_weights_path)
        self.decoder = DepthDecoder(self.encoder.num_channels, num_scales=num_scales)

    def encode(self, image: Tensor) -> list[Tensor]:
        """(B, 3, H, W) -> five encoder feature maps, finest first."""
        return self.encoder(image)

    def decode(self, features: list[Tensor], output_size: tuple[int, int]) -> DepthOutput:
        """Encoder features and the image size (H, W) -> disparities and scale-0 depth (float32,
        also where the decoder runs under autocast; float64 for a network in float64)."""
        disparities = [at_least_float32(d) for d in self.decoder(features, output_size)]
        depth = disparity_to_depth(disparities[0], self.min_depth, self.max_depth)
        return DepthOutput(disparities=disparities, depth=depth)

    def forward(self, image: Tensor) -> DepthOutput:
        return self.decode(self.encode(image), (image.shape[-2], image.shape[-1]))
