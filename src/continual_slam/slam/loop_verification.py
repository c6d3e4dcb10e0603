"""Geometric verification of loop candidates before they enter the pose graph.

The later frame's predicted depth and the loop transform warp the earlier image into the later
view; a true loop with a good transform reconstructs the later image (low photometric error over
a large overlap), a false match or a wrong transform does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from continual_slam.geometry import warp_image
from continual_slam.losses.photometric import photometric_error

# Why a candidate was turned away, in the order they are checked.
NON_FINITE_POSE = "non_finite_pose"
IMPLAUSIBLE_TRANSLATION = "implausible_translation"
LOW_OVERLAP = "low_overlap"
PHOTOMETRIC_INCONSISTENT = "photometric_inconsistent"
REJECTION_REASONS = (
    NON_FINITE_POSE,
    IMPLAUSIBLE_TRANSLATION,
    LOW_OVERLAP,
    PHOTOMETRIC_INCONSISTENT,
)
ACCEPTED = "accepted"


@dataclass
class Verification:
    """reason: ACCEPTED or one of REJECTION_REASONS; photometric_error: mean over the overlap
    (SSIM + L1 mix, 0 = identical); overlap: fraction of the later frame's comparable pixels
    (finite depth, inside its valid mask) that land inside the earlier image. Both are None when
    the check stopped before warping."""

    reason: str
    photometric_error: float | None = None
    overlap: float | None = None

    @property
    def accepted(self) -> bool:
        return self.reason == ACCEPTED


class PhotometricVerifier:
    """Accepts a loop whose warp explains the later image.

    max_photometric_error: largest mean photometric error over the overlap (the loss's
    0.85 SSIM + 0.15 L1 mix); min_overlap: smallest fraction of valid pixels;
    max_translation_m: longest loop translation believed (a revisit is near the earlier place).
    """

    def __init__(
        self,
        max_photometric_error: float = 0.15,
        min_overlap: float = 0.5,
        max_translation_m: float = 10.0,
    ) -> None:
        if not max_photometric_error > 0 or not 0 <= min_overlap <= 1 or not max_translation_m > 0:
            raise ValueError(
                "need max_photometric_error > 0, 0 <= min_overlap <= 1, max_translation_m > 0"
            )
        self.max_photometric_error = max_photometric_error
        self.min_overlap = min_overlap
        self.max_translation_m = max_translation_m

    @torch.no_grad()
    def __call__(
        self,
        image_later: Tensor,
        image_earlier: Tensor,
        depth_later: Tensor,
        K: Tensor,
        T_earlier_later: np.ndarray,
        valid_mask_later: Tensor | None = None,
    ) -> Verification:
        """image_later, image_earlier: (3, H, W) in [0, 1]; depth_later: (1, H, W) metres;
        K: (3, 3); T_earlier_later: (4, 4) the later camera in the earlier one's frame;
        valid_mask_later: (1, H, W), 1 where a pixel may be compared, or None. Pixels without a
        finite depth (sky in ground truth, a broken prediction) are left out of the comparison."""
        T = np.asarray(T_earlier_later, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            return Verification(NON_FINITE_POSE)
        if float(np.linalg.norm(T[:3, 3])) > self.max_translation_m:
            return Verification(IMPLAUSIBLE_TRANSLATION)
        target = image_later[None].float()
        warped, valid = warp_image(
            image_earlier[None].to(target),
            depth_later[None].to(target),
            torch.as_tensor(T, dtype=target.dtype, device=target.device)[None],
            K[None].to(target),
        )
        comparable = torch.isfinite(depth_later[None].to(target.device))
        if valid_mask_later is not None:
            comparable = comparable & (valid_mask_later[None].to(target.device) > 0.5)
        valid = valid & comparable
        overlap = float(valid.sum()) / max(int(comparable.sum()), 1)
        if not bool(valid.any()) or overlap < self.min_overlap:
            return Verification(LOW_OVERLAP, overlap=overlap)
        error = float(photometric_error(target, warped)[valid].mean())
        reason = ACCEPTED if error <= self.max_photometric_error else PHOTOMETRIC_INCONSISTENT
        return Verification(reason, photometric_error=error, overlap=overlap)
