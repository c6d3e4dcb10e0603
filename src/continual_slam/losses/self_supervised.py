"""The full self-supervised objective ``L = L_pr + gamma L_sm + lambda L_vel`` over scales."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from continual_slam.geometry import disparity_to_depth, reproject_to_grid, sample_grid
from continual_slam.losses.photometric import (
    SSIMReference,
    photometric_error,
    ssim_reference,
)
from continual_slam.losses.reprojection import min_reprojection_loss
from continual_slam.losses.smoothness import edge_aware_smoothness
from continual_slam.losses.velocity import VELOCITY_REDUCTIONS, VelocityReduction, velocity_loss


@dataclass
class LossTerms:
    """Result of :class:`SelfSupervisedLoss`.

    ``total = photometric + smoothness_weight * smoothness + velocity_weight * velocity``; the
    parts are unweighted batch means (photometric and smoothness also averaged over scales, the
    smoothness already carrying its ``1 / 2**s`` scale factor).

    Attributes:
        total: () batch mean of ``total_per_sample``; the value to back-propagate.
        photometric: () auto-masked minimum reprojection loss.
        smoothness: () edge-aware smoothness.
        velocity: () velocity supervision.
        total_per_sample: (B,) total loss of each sample (for replay mixing).
        automask_fraction: () fraction of pixels kept by the auto-mask, over scales (detached).
        warped: S detached (B, 3, H, W) sources warped into the target at scale 0, for logging
            (empty when scale 0 is not among the scales).
    """

    total: torch.Tensor
    photometric: torch.Tensor
    smoothness: torch.Tensor
    velocity: torch.Tensor
    total_per_sample: torch.Tensor
    automask_fraction: torch.Tensor
    warped: list[torch.Tensor]


def identity_reprojection_errors(
    target: torch.Tensor,
    sources: list[torch.Tensor],
    ssim_weight: float = 0.85,
    reference: SSIMReference | None = None,
) -> torch.Tensor:
    """Photometric error of each unwarped source against the target (for auto-masking).

    They depend on the images only, so a caller can compute them once per triplet and reuse them
    across scales and update cycles.

    Args:
        target: (B, 3, H, W) target image.
        sources: S source images, each (B, 3, H, W).
        ssim_weight: weight of the SSIM term.
        reference: ``ssim_reference(target)`` when the caller has it; computed here when None.

    Returns:
        (B, S, H, W) errors.
    """
    if reference is None:
        reference = ssim_reference(target)
    return torch.cat(
        [photometric_error(target, source, ssim_weight, reference) for source in sources], dim=1
    )


class SelfSupervisedLoss(nn.Module):
    """Monodepth2-style multi-scale loss with velocity supervision (CL-SLAM).

    Per scale the disparity is upsampled to full resolution, converted to depth and used to warp
    every full-resolution source into the target; the auto-masked minimum reprojection loss is
    added to ``smoothness_weight / 2**s`` times the smoothness of the scale's own disparity. The
    scales are averaged and ``velocity_weight`` times the velocity loss is added; the velocity
    loss averages its per-source terms (``velocity_reduction="mean"``, the authors' code; ``"sum"``
    doubles its weight for a triplet, see :func:`velocity_loss`).

    Pixels whose warp leaves the source image are not masked (border padding, as in Monodepth2);
    the per-pixel minimum over sources mostly picks a source that sees them.

    `scales` (default: all ``num_scales``) restricts the photometric and smoothness terms to
    the listed scales, averaged over them: an approximation that saves the full-resolution
    warps and SSIM of the others (e.g. ``[0]`` during online adaptation,
    `adaptation.loss_scales`); the decoder still predicts every scale.
    """

    def __init__(
        self,
        ssim_weight: float = 0.85,
        smoothness_weight: float = 1e-3,
        velocity_weight: float = 0.05,
        automask: bool = True,
        num_scales: int = 4,
        min_depth: float = 0.1,
        max_depth: float | None = None,
        identity_noise_std: float = 1e-5,
        scales: list[int] | None = None,
        velocity_reduction: VelocityReduction = "mean",
    ) -> None:
        super().__init__()
        if velocity_reduction not in VELOCITY_REDUCTIONS:
            raise ValueError(
                f"velocity_reduction must be one of {VELOCITY_REDUCTIONS}, "
                f"got {velocity_reduction!r}"
            )
        self.scales = list(range(num_scales)) if scales is None else [int(s) for s in scales]
        if not self.scales or any(not 0 <= s < num_scales for s in self.scales):
            raise ValueError(
                f"loss scales must be a non-empty subset of 0..{num_scales - 1}, got {scales}"
            )
        if len(set(self.scales)) != len(self.scales):
            raise ValueError(f"loss scales repeat a scale: {scales}")
        self.ssim_weight = ssim_weight
        self.smoothness_weight = smoothness_weight
        self.velocity_weight = velocity_weight
        self.velocity_reduction = velocity_reduction
        self.automask = automask
        self.num_scales = num_scales
        self.min_depth = min_depth
        self.max_depth = max_depth
        self.identity_noise_std = identity_noise_std

    def forward(
        self,
        target: torch.Tensor,
        sources: list[torch.Tensor],
        T_source_target: list[torch.Tensor],
        disparities: list[torch.Tensor],
        K: torch.Tensor,
        distances_m: torch.Tensor,
        translations: torch.Tensor,
        valid_mask: torch.Tensor | None = None,
        identity_errors: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> LossTerms:
        """Compute the loss terms.

        Args:
            target: (B, 3, H, W) target image in [0, 1].
            sources: S source images, each (B, 3, H, W).
            T_source_target: S transforms, each (B, 4, 4), target frame to source frame.
            disparities: ``num_scales`` target disparities in [0, 1], each (B, 1, H_s, W_s),
                scale 0 (full resolution) first.
            K: (B, 3, 3) intrinsics at (H, W).
            distances_m: (B, S) travelled distance to each source in metres.
            translations: (B, S, 3) predicted translation to each source in metres.
            valid_mask: (B, 1, H, W), 1 = use the pixel (e.g. no dynamic object); None = all.
            identity_errors: (B, S, H, W) precomputed :func:`identity_reprojection_errors`;
                computed here when None. Ignored without auto-masking.
            generator: random generator for the auto-mask tie-breaking noise.

        Returns:
            The loss terms.
        """
        if len(disparities) != self.num_scales:
            raise ValueError(f"expected {self.num_scales} disparities, got {len(disparities)}")
        if len(sources) != len(T_source_target):
            raise ValueError(f"got {len(sources)} sources but {len(T_source_target)} transforms")
        height, width = target.shape[-2:]
        reference = ssim_reference(target)
        if not self.automask:
            identity_errors = None
        elif identity_errors is None:
            identity_errors = identity_reprojection_errors(
                target, sources, self.ssim_weight, reference
            )

        photometric = target.new_zeros(target.shape[0])
        smoothness = target.new_zeros(target.shape[0])
        automask_fraction = target.new_zeros(())
        warped_scale0: list[torch.Tensor] = []
        for scale in self.scales:
            disparity = disparities[scale]
            disparity_full = disparity
            if disparity.shape[-2:] != (height, width):
                disparity_full = F.interpolate(
                    disparity, size=(height, width), mode="bilinear", align_corners=False
                )
            depth = disparity_to_depth(disparity_full, self.min_depth, self.max_depth)
            errors = []
            for source, transform in zip(sources, T_source_target, strict=True):
                warped = sample_grid(source, reproject_to_grid(depth, transform, K))
                errors.append(photometric_error(target, warped, self.ssim_weight, reference))
                if scale == 0:
                    warped_scale0.append(warped.detach())
            loss, automask = min_reprojection_loss(
                torch.cat(errors, dim=1),
                identity_errors,
                identity_noise_std=self.identity_noise_std,
                generator=generator,
                valid_mask=valid_mask,
            )
            photometric = photometric + loss
            smoothness = smoothness + edge_aware_smoothness(disparity, target) / 2**scale
            automask_fraction = automask_fraction + automask.float().mean()

        photometric = photometric / len(self.scales)
        smoothness = smoothness / len(self.scales)
        velocity = velocity_loss(translations, distances_m, self.velocity_reduction)
        total_per_sample = (
            photometric + self.smoothness_weight * smoothness + self.velocity_weight * velocity
        )
        return LossTerms(
            total=total_per_sample.mean(),
            photometric=photometric.mean(),
            smoothness=smoothness.mean(),
            velocity=velocity.mean(),
            total_per_sample=total_per_sample,
            automask_fraction=(automask_fraction / len(self.scales)).detach(),
            warped=warped_scale0,
        )
