"""The standard depth errors (Eigen et al. 2014) of one image and their mean over many.

As Monodepth2 reports them: valid pixels are those whose ground truth is finite and inside
[min_depth_m, max_depth_m]; the prediction is resized bilinearly to the ground truth's size and
clamped to the same limits before the errors; errors are averaged per image, then over images.
`metric` scores the prediction as it is (the method is metric); `median_scaled` first multiplies
it by median(gt) / median(pred) over the valid pixels (Monodepth2's convention for monocular
methods).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

DEPTH_ERROR_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


@dataclass(frozen=True)
class DepthScore:
    """One image's depth errors."""

    metric: dict[str, float]  # the seven values of the prediction as it is (metres)
    median_scaled: dict[str, float]  # after multiplying the prediction by scale_factor
    scale_factor: float  # median(gt) / median(pred) over the valid pixels
    valid_pixels: int


def _as_image(depth, name: str) -> np.ndarray:
    """(H, W) float64 from an (H, W) or (1, H, W) numpy array or torch tensor."""
    if hasattr(depth, "detach"):  # a torch tensor; evaluation does not need torch itself
        depth = depth.detach().cpu().numpy()
    image = np.asarray(depth, np.float64)
    if image.ndim == 3 and image.shape[0] == 1:
        image = image[0]
    if image.ndim != 2:
        raise ValueError(f"{name} must be (H, W) or (1, H, W), got shape {np.shape(depth)}")
    return image


def _errors(pred_m: np.ndarray, gt_m: np.ndarray) -> dict[str, float]:
    """The seven errors of (M,) predicted against (M,) ground-truth depths, both > 0."""
    ratio = np.maximum(pred_m / gt_m, gt_m / pred_m)
    difference_m = pred_m - gt_m
    values = {
        "abs_rel": np.mean(np.abs(difference_m) / gt_m),
        "sq_rel": np.mean(difference_m**2 / gt_m),
        "rmse": np.sqrt(np.mean(difference_m**2)),
        "rmse_log": np.sqrt(np.mean((np.log(pred_m) - np.log(gt_m)) ** 2)),
        "a1": np.mean(ratio < 1.25),
        "a2": np.mean(ratio < 1.25**2),
        "a3": np.mean(ratio < 1.25**3),
    }
    return {name: float(values[name]) for name in DEPTH_ERROR_NAMES}


def score_depth(
    pred_m, gt_m, min_depth_m: float = 1e-3, max_depth_m: float = 80.0
) -> DepthScore | None:
    """The errors of predicted against ground-truth z-depth, both (H, W) or (1, H, W) in metres.

    gt_m may hold inf (sky), NaN or 0 (no measurement): such pixels are not scored. A prediction
    of another size is resized bilinearly to gt_m's. None when no pixel is valid.
    """
    if not 0 < min_depth_m < max_depth_m:
        raise ValueError(
            f"depth limits need 0 < min_depth_m < max_depth_m, got {min_depth_m}, {max_depth_m}"
        )
    pred = _as_image(pred_m, "pred_m")
    gt = _as_image(gt_m, "gt_m")
    if pred.shape != gt.shape:
        pred = cv2.resize(pred, (gt.shape[1], gt.shape[0]), interpolation=cv2.INTER_LINEAR)
    valid = np.isfinite(gt) & (gt >= min_depth_m) & (gt <= max_depth_m)  # min_depth_m > 0
    if not valid.any():
        return None
    pred, gt = pred[valid], gt[valid]
    scale_factor = float(np.median(gt) / np.median(pred))
    return DepthScore(
        metric=_errors(np.clip(pred, min_depth_m, max_depth_m), gt),
        median_scaled=_errors(np.clip(pred * scale_factor, min_depth_m, max_depth_m), gt),
        scale_factor=scale_factor,
        valid_pixels=int(valid.sum()),
    )


def summarise_depth_scores(scores: Sequence[DepthScore]) -> dict[str, float | int | None]:
    """Means over images of each error (`depth_<name>`, `depth_median_scaled_<name>`), the mean
    and population std of the scale factors and `depth_frames_scored`; None values without
    scores."""

    def mean(values: list[float]) -> float | None:
        return float(np.mean(values)) if values else None

    summary: dict[str, float | int | None] = {}
    for name in DEPTH_ERROR_NAMES:
        summary[f"depth_{name}"] = mean([score.metric[name] for score in scores])
    for name in DEPTH_ERROR_NAMES:
        summary[f"depth_median_scaled_{name}"] = mean(
            [score.median_scaled[name] for score in scores]
        )
    factors = [score.scale_factor for score in scores]
    summary["depth_scale_factor_mean"] = mean(factors)
    summary["depth_scale_factor_std"] = float(np.std(factors)) if factors else None
    summary["depth_frames_scored"] = len(scores)
    return summary
