"""Minimum reprojection loss with auto-masking (paper eq. L_p, mu_mask, L_pr)."""

from __future__ import annotations

import torch


def min_reprojection_loss(
    reprojection_errors: torch.Tensor,
    identity_errors: torch.Tensor | None,
    identity_noise_std: float = 1e-5,
    generator: torch.Generator | None = None,
    valid_mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample ``L_pr = mean over pixels of (mu_mask * valid * min_s L_sim(I_t, I_s->t))``.

    Auto-masking keeps a pixel only where the best warped error is below the best unwarped
    (identity) error; tiny Gaussian noise on the identity errors breaks ties, e.g. on textureless
    regions. This follows the paper's definition: masked pixels contribute 0 and the mean is over
    all pixels. Monodepth2 instead takes the minimum over warped and identity errors together,
    so its masked pixels contribute their identity error (constant w.r.t. the networks).

    Args:
        reprojection_errors: (B, S, H, W) error of each warped source against the target.
        identity_errors: (B, S, H, W) error of each unwarped source, or None for no auto-mask.
        identity_noise_std: standard deviation of the tie-breaking noise.
        generator: random generator for the noise, for reproducibility.
        valid_mask: (B, 1, H, W) bool or float, 1 = use the pixel (e.g. no dynamic object).

    Returns:
        loss_per_sample (B,) and automask (B, 1, H, W) bool (all True without identity errors).
    """
    if reprojection_errors.ndim != 4:
        raise ValueError(
            f"reprojection_errors must be (B, S, H, W), got {tuple(reprojection_errors.shape)}"
        )
    min_error = reprojection_errors.min(dim=1, keepdim=True).values
    if identity_errors is None:
        automask = torch.ones_like(min_error, dtype=torch.bool)
    else:
        if identity_errors.shape != reprojection_errors.shape:
            raise ValueError(
                f"identity_errors {tuple(identity_errors.shape)} must match "
                f"reprojection_errors {tuple(reprojection_errors.shape)}"
            )
        noise_device = generator.device if generator is not None else identity_errors.device
        noise = torch.randn(
            identity_errors.shape,
            generator=generator,
            device=noise_device,
            dtype=identity_errors.dtype,
        ).to(identity_errors.device)
        noisy_identity = identity_errors + identity_noise_std * noise
        min_identity = noisy_identity.min(dim=1, keepdim=True).values
        automask = min_error < min_identity
    weight = automask.to(min_error.dtype)
    if valid_mask is not None:
        weight = weight * valid_mask.to(min_error.dtype)
    return (weight * min_error).mean(dim=(1, 2, 3)), automask
