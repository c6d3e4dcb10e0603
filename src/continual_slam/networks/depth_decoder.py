"""Monodepth2 depth decoder that also accepts image sizes that are not multiples of 32."""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def _reflection_pad(x: Tensor) -> Tensor:
    """Pad H and W by one pixel by reflection.

    Reflection is undefined for a 1-pixel side (the /32 map of a 32-pixel-high image); there
    the single pixel is repeated, which is what reflection degenerates to.
    """
    if min(x.shape[-2:]) > 1:
        return F.pad(x, (1, 1, 1, 1), mode="reflect")
    x = F.pad(x, (0, 0, 1, 1), mode="reflect" if x.shape[-2] > 1 else "replicate")
    return F.pad(x, (1, 1, 0, 0), mode="reflect" if x.shape[-1] > 1 else "replicate")


class Conv3x3(nn.Module):
    """3x3 convolution with reflection padding, (B, C_in, H, W) -> (B, C_out, H, W)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, kernel_size=3)

    def forward(self, x: Tensor) -> Tensor:
        return self.conv(_reflection_pad(x))


class ConvBlock(nn.Module):
    """Conv3x3 followed by ELU."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = Conv3x3(in_channels, out_channels)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    """Monodepth2 U-Net decoder from five encoder maps to sigmoid disparities.

    Each level upsamples (nearest) to the size of the next finer encoder map, so the outputs
    follow the encoder's ladder exactly: for an (H, W) image, scale s in 1..num_scales-1 is
    (ceil(H / 2^s), ceil(W / 2^s)) and scale 0 is (H, W) itself. For sizes that are multiples of
    32 this is Monodepth2's fixed x2 upsampling.

    Modules live in ``convs`` under the CL-SLAM names ``upconv_{level}_{0|1}`` and
    ``dispconv_{scale}``.
    """

    def __init__(
        self,
        encoder_channels: Sequence[int] = (64, 64, 128, 256, 512),
        decoder_channels: Sequence[int] = (16, 32, 64, 128, 256),
        num_scales: int = 4,
    ) -> None:
        super().__init__()
        if len(encoder_channels) != 5 or len(decoder_channels) != 5:
            raise ValueError("encoder_channels and decoder_channels need five entries each")
        if not 1 <= num_scales <= 5:
            raise ValueError(f"num_scales must be in 1..5, got {num_scales}")
        self.num_scales = num_scales
        self.convs = nn.ModuleDict()
        for level in range(4, -1, -1):
            in_channels = encoder_channels[-1] if level == 4 else decoder_channels[level + 1]
            self.convs[f"upconv_{level}_0"] = ConvBlock(in_channels, decoder_channels[level])
            skip_channels = encoder_channels[level - 1] if level > 0 else 0
            self.convs[f"upconv_{level}_1"] = ConvBlock(
                decoder_channels[level] + skip_channels, decoder_channels[level]
            )
        for scale in range(num_scales):
            self.convs[f"dispconv_{scale}"] = Conv3x3(decoder_channels[scale], 1)

    def forward(self, features: Sequence[Tensor], output_size: tuple[int, int]) -> list[Tensor]:
        """Five encoder maps (finest first) and the image size (H, W) -> ``num_scales``
        disparities (B, 1, H_s, W_s) in (0, 1), scale 0 (full resolution) first."""
        if len(features) != 5:
            raise ValueError(f"expected 5 feature maps, got {len(features)}")
        coarse_first: list[Tensor] = []
        x = features[-1]
        for level in range(4, -1, -1):
            x = self.convs[f"upconv_{level}_0"](x)
            if level > 0:
                skip = features[level - 1]
                x = torch.cat([F.interpolate(x, size=skip.shape[-2:], mode="nearest"), skip], 1)
            else:
                x = F.interpolate(x, size=tuple(output_size), mode="nearest")
            x = self.convs[f"upconv_{level}_1"](x)
            if level < self.num_scales:
                coarse_first.append(torch.sigmoid(self.convs[f"dispconv_{level}"](x)))
        return coarse_first[::-1]
