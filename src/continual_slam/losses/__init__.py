"""Self-supervised losses: photometric (SSIM + L1), min reprojection with auto-masking,
edge-aware smoothness and velocity supervision."""

from continual_slam.losses.photometric import photometric_error, ssim_dissimilarity
from continual_slam.losses.reprojection import min_reprojection_loss
from continual_slam.losses.self_supervised import (
    LossTerms,
    SelfSupervisedLoss,
    identity_reprojection_errors,
)
from continual_slam.losses.smoothness import edge_aware_smoothness
from continual_slam.losses.velocity import velocity_loss

__all__ = [
    "LossTerms",
    "SelfSupervisedLoss",
    "edge_aware_smoothness",
    "identity_reprojection_errors",
    "min_reprojection_loss",
    "photometric_error",
    "ssim_dissimilarity",
    "velocity_loss",
]
