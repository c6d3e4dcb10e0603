"""Depth and pose networks (ResNet-18 encoders, Monodepth2 decoders) and checkpoint import."""

from continual_slam.networks.checkpoints import (
    load_clslam_weights,
    load_monodepth2_weights,
    load_weights,
    save_clslam_weights,
    save_weights,
    to_clslam_state_dicts,
    to_monodepth2_state_dicts,
)
from continual_slam.networks.depth_decoder import DepthDecoder
from continual_slam.networks.depth_net import DepthNet, DepthOutput
from continual_slam.networks.freezing import is_frozen, set_requires_grad
from continual_slam.networks.pose_decoder import PoseDecoder
from continual_slam.networks.pose_net import PoseNet, PoseOutput
from continual_slam.networks.resnet_encoder import ResNetEncoder

__all__ = [
    "DepthDecoder",
    "DepthNet",
    "DepthOutput",
    "PoseDecoder",
    "PoseNet",
    "PoseOutput",
    "ResNetEncoder",
    "is_frozen",
    "load_clslam_weights",
    "load_monodepth2_weights",
    "load_weights",
    "save_clslam_weights",
    "save_weights",
    "set_requires_grad",
    "to_clslam_state_dicts",
    "to_monodepth2_state_dicts",
]
