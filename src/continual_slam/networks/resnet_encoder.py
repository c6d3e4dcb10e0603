"""ResNet-18 feature encoder (torchvision architecture, Monodepth2 input handling)."""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import Tensor, nn

from continual_slam.networks.state_dicts import load_state_dict_strict, read_state_dict


class ResNetEncoder(nn.Module):
    """ResNet-18 without its classifier, returning the feature map of every stage.

    Input: RGB in [0, 1], (B, 3 * num_input_images, H, W). Output: five maps with
    ``num_channels`` channels at strides 2, 4, 8, 16, 32; stage s has size
    (ceil(H / 2^s), ceil(W / 2^s)) for s = 1..5.

    ``weights_path`` is a local torchvision-style ResNet-18 state dict (``fc.*`` is ignored);
    without it the weights are randomly initialised. Nothing is ever downloaded.
    """

    num_channels: tuple[int, ...] = (64, 64, 128, 256, 512)

    def __init__(self, num_input_images: int = 1, weights_path: str | Path | None = None) -> None:
        super().__init__()
        if num_input_images < 1:
            raise ValueError(f"num_input_images must be >= 1, got {num_input_images}")
        self.num_input_images = num_input_images
        self.resnet = torchvision.models.resnet18(weights=None)
        self.resnet.fc = nn.Identity()
        if num_input_images > 1:
            self.resnet.conv1 = nn.Conv2d(
                3 * num_input_images, 64, kernel_size=7, stride=2, padding=3, bias=False
            )
            # Same initialisation torchvision gives its own conv1.
            nn.init.kaiming_normal_(self.resnet.conv1.weight, mode="fan_out", nonlinearity="relu")
        if weights_path is not None:
            self._load_torchvision_weights(Path(weights_path))

    def _load_torchvision_weights(self, path: Path) -> None:
        state = {k: v for k, v in read_state_dict(path).items() if not k.startswith("fc.")}
        conv1 = state.get("conv1.weight")
        n = self.num_input_images
        if n > 1 and isinstance(conv1, Tensor) and conv1.dim() == 4 and conv1.shape[1] == 3:
            # Monodepth2's multi-image init: the stacked frames share the RGB filters, scaled so
            # that n identical frames give the same activation as one.
            state["conv1.weight"] = torch.cat([conv1] * n, dim=1) / n
        load_state_dict_strict(self.resnet, state, str(path))

    def forward(self, image: Tensor) -> list[Tensor]:
        """(B, 3 * num_input_images, H, W) in [0, 1] -> five feature maps, finest first."""
        r = self.resnet
        x = (image - 0.45) / 0.225
        f1 = r.relu(r.bn1(r.conv1(x)))
        f2 = r.layer1(r.maxpool(f1))
        f3 = r.layer2(f2)
        f4 = r.layer3(f3)
        f5 = r.layer4(f4)
        return [f1, f2, f3, f4, f5]
