"""Geometric verification of loop candidates before they enter the pose graph.

The later frame's predicted depth and the loop transform warp the earlier image into the later
view; a true loop with a good transform reconstructs the later image (low photometric error over
a large overlap), a false match or a wrong transform does not.

How low is low depends on the images and on how well the networks are trained (a barely trained
DepthNet leaves every warp at 0.3, a trained one reaches 0.1 on consecutive frames), so by
default the error is judged against the scene's own odometry steps, warped with the same networks
(``threshold="relative"``, the reference comes from
:class:`~continual_slam.slam.reference_error.OdometryErrorReference`); ``threshold="absolute"``
compares it with a fixed ``max_photometric_error`` instead.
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
NO_REFERENCE = "no_reference"
PHOTOMETRIC_INCONSISTENT = "photometric_inconsistent"
REJECTION_REASONS = (
    NON_FINITE_POSE,
    IMPLAUSIBLE_TRANSLATION,
    LOW_OVERLAP,
    NO_REFERENCE,
    PHOTOMETRIC_INCONSISTENT,
)
ACCEPTED = "accepted"
THRESHOLDS = ("relative", "absolute")


@dataclass
class Verification:
    """reason: ACCEPTED or one of REJECTION_REASONS; photometric_error: mean over the overlap
    (SSIM + L1 mix, 0 = identical); overlap: fraction of the later frame's comparable pixels
    (finite depth, inside its valid mask) that land inside the earlier image; max_error: the
    threshold the error was held against (relative: ratio times reference_error). The numbers
    are None when the check stopped before them."""

    reason: str
    photometric_error: float | None = None
    overlap: float | None = None
    reference_error: float | None = None
    max_error: float | None = None

    @property
    def accepted(self) -> bool:
        return self.reason == ACCEPTED


@torch.no_grad()
def warp_error(
    image_later: Tensor,
    image_earlier: Tensor,
    depth_later: Tensor,
    K: Tensor,
    T_earlier_later: np.ndarray,
    valid_mask_later: Tensor | None = None,
) -> tuple[float | None, float]:
    """Mean photometric error of the earlier image warped into the later view, and the overlap.

    image_later, image_earlier: (3, H, W) in [0, 1]; depth_later: (1, H, W) metres; K: (3, 3);
    T_earlier_later: (4, 4) the later camera in the earlier one's frame; valid_mask_later:
    (1, H, W), 1 where a pixel may be compared, or None. Pixels without a finite depth are left
    out. The error is None when no pixel overlaps.
    """
    target = image_later[None].float()
    warped, valid = warp_image(
        image_earlier[None].to(target),
        depth_later[None].to(target),
        torch.as_tensor(np.asarray(T_earlier_later), dtype=target.dtype, device=target.device)[
            None
        ],
        K[None].to(target),
    )
    comparable = torch.isfinite(depth_later[None].to(target.device))
    if valid_mask_later is not None:
        comparable = comparable & (valid_mask_later[None].to(target.device) > 0.5)
    valid = valid & comparable
    overlap = float(valid.sum()) / max(int(comparable.sum()), 1)
    if not bool(valid.any()):
        return None, overlap
    return float(photometric_error(target, warped)[valid].mean()), overlap


class PhotometricVerifier:
    """Accepts a loop whose warp explains the later image.

    threshold: ``relative`` (accept an error up to max_error_ratio times the reference error,
    the running median of the scene's odometry steps) or ``absolute`` (up to
    max_photometric_error); both use the loss's 0.85 SSIM + 0.15 L1 mix. min_overlap: smallest
    fraction of valid pixels; max_translation_m: longest loop translation believed (a revisit is
    near the earlier place); reference_window: odometry steps in the running median.
    """

    def __init__(
        self,
        threshold: str = "relative",
        max_error_ratio: float = 1.05,
        max_photometric_error: float = 0.15,
        min_overlap: float = 0.5,
        max_translation_m: float = 10.0,
        reference_window: int = 20,
    ) -> None:
        if threshold not in THRESHOLDS:
            raise ValueError(f"threshold must be one of {THRESHOLDS}, got {threshold!r}")
        if not max_error_ratio > 0 or not max_photometric_error > 0:
            raise ValueError("need max_error_ratio > 0 and max_photometric_error > 0")
        if not 0 <= min_overlap <= 1 or not max_translation_m > 0 or reference_window < 1:
            raise ValueError(
                "need 0 <= min_overlap <= 1, max_translation_m > 0 and reference_window >= 1"
            )
        self.threshold = threshold
        self.max_error_ratio = max_error_ratio
        self.max_photometric_error = max_photometric_error
        self.min_overlap = min_overlap
        self.max_translation_m = max_translation_m
        self.reference_window = reference_window

    @property
    def needs_reference(self) -> bool:
        return self.threshold == "relative"

    def max_error(self, reference_error: float | None) -> float | None:
        """The largest accepted photometric error (None: relative without a reference yet)."""
        if not self.needs_reference:
            return self.max_photometric_error
        return None if reference_error is None else self.max_error_ratio * reference_error

    @torch.no_grad()
    def __call__(
        self,
        image_later: Tensor,
        image_earlier: Tensor,
        depth_later: Tensor,
        K: Tensor,
        T_earlier_later: np.ndarray,
        valid_mask_later: Tensor | None = None,
        reference_error: float | None = None,
    ) -> Verification:
        """Arguments as :func:`warp_error`; reference_error: the scene's odometry-step error
        (relative threshold; a relative verifier without one rejects with NO_REFERENCE)."""
        T = np.asarray(T_earlier_later, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            return Verification(NON_FINITE_POSE)
        if float(np.linalg.norm(T[:3, 3])) > self.max_translation_m:
            return Verification(IMPLAUSIBLE_TRANSLATION)
        error, overlap = warp_error(image_later, image_earlier, depth_later, K, T, valid_mask_later)
        if error is None or overlap < self.min_overlap:
            return Verification(LOW_OVERLAP, overlap=overlap)
        max_error = self.max_error(reference_error)
        if max_error is None:
            return Verification(NO_REFERENCE, error, overlap)
        reason = ACCEPTED if error <= max_error else PHOTOMETRIC_INCONSISTENT
        return Verification(reason, error, overlap, reference_error, max_error)
