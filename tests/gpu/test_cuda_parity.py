"""The hand-written autograd Functions, the loss and the fast path on CUDA, against the CPU.

Skipped without a CUDA device; scripts/gpu_check.sh runs this module on a machine with one.
CSLAM_PARITY_DEVICE=cpu runs it against the CPU itself, to check the module's own code on a
machine without a GPU (then every comparison holds trivially).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from scripts.benchmarking import bench_scene, compose_benchmark_config, run_online
from tests.data.test_augmentation import random_triplet

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.geometry.projection import reproject_to_grid
from continual_slam.learning import forward_triplet
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.losses.photometric import ssim_dissimilarity, ssim_reference
from continual_slam.networks import DepthNet, PoseNet

DEVICE = os.environ.get("CSLAM_PARITY_DEVICE", "cuda")
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
pytestmark = pytest.mark.skipif(
    DEVICE == "cuda" and not torch.cuda.is_available(),
    reason="no CUDA device (scripts/gpu_check.sh runs these where one is lent)",
)


def _random_motion(batch: int, generator: torch.Generator) -> torch.Tensor:
    """(B, 4, 4) float64 small rotations about y and forward translations."""
    T = torch.eye(4, dtype=torch.float64).repeat(batch, 1, 1)
    yaw = 0.1 * torch.rand(batch, generator=generator, dtype=torch.float64)
    T[:, 0, 0], T[:, 0, 2] = torch.cos(yaw), torch.sin(yaw)
    T[:, 2, 0], T[:, 2, 2] = -torch.sin(yaw), torch.cos(yaw)
    T[:, :3, 3] = 0.5 * torch.rand(batch, 3, generator=generator, dtype=torch.float64)
    return T


def _intrinsics(batch: int, height: int, width: int) -> torch.Tensor:
    K = torch.tensor(
        [[0.58 * width, 0.0, 0.5 * width], [0.0, 1.92 * height, 0.5 * height], [0.0, 0.0, 1.0]],
        dtype=torch.float64,
    )
    return K.repeat(batch, 1, 1)


def test_ssim_closed_form_gradient_passes_gradcheck_on_the_device():
    generator = torch.Generator().manual_seed(1)
    x = torch.rand(1, 3, 5, 7, generator=generator, dtype=torch.float64).to(DEVICE)
    y = torch.rand(1, 3, 5, 7, generator=generator, dtype=torch.float64).to(DEVICE)
    reference = ssim_reference(x)
    assert torch.autograd.gradcheck(
        lambda y: ssim_dissimilarity(x, y, reference), (y.requires_grad_(),)
    )


def test_reproject_to_grid_passes_gradcheck_on_the_device():
    generator = torch.Generator().manual_seed(5)
    K = _intrinsics(2, 4, 5).to(DEVICE)
    depth = 1.0 + 5.0 * torch.rand(2, 1, 4, 5, generator=generator, dtype=torch.float64)
    T = _random_motion(2, generator)
    assert torch.autograd.gradcheck(
        lambda d, T: reproject_to_grid(d, T, K),
        (depth.to(DEVICE).requires_grad_(), T.to(DEVICE).requires_grad_()),
    )


def _loss_and_gradients(device: str) -> tuple[torch.Tensor, list[torch.Tensor]]:
    torch.manual_seed(0)
    depth_net, pose_net = DepthNet().to(device), PoseNet().to(device)
    triplet = random_triplet(batch_size=2, height=32, width=64).to(device)
    prediction = forward_triplet(
        depth_net, pose_net, SelfSupervisedLoss(), triplet, torch.Generator().manual_seed(0)
    )
    prediction.terms.total.backward()
    decoders = [*depth_net.decoder.parameters(), *pose_net.decoder.parameters()]
    return prediction.terms.total.detach().cpu(), [p.grad.cpu() for p in decoders]


def test_the_loss_and_its_gradients_on_the_device_equal_the_cpus():
    cpu_loss, cpu_gradients = _loss_and_gradients("cpu")
    loss, gradients = _loss_and_gradients(DEVICE)
    torch.testing.assert_close(loss, cpu_loss, rtol=1e-4, atol=1e-6)
    for gradient, expected in zip(gradients, cpu_gradients, strict=True):
        scale = expected.abs().max().clamp(min=1e-12)
        assert (gradient - expected).abs().max() / scale < 1e-2


def test_the_fast_path_equals_the_naive_step_on_the_device():
    cfg = compose_benchmark_config(CONF_DIR, "dual", 32, 64, 2, device=DEVICE)
    scene = bench_scene(cfg, num_frames=6)
    fast = run_online(cfg, scene, 1, FastPathOptions())
    naive = run_online(cfg, scene, 1, FastPathOptions.naive())
    # CUDA kernels need not sum in the same order for the two paths' batch shapes
    np.testing.assert_allclose(fast.steps, naive.steps, rtol=0, atol=1e-4)
    np.testing.assert_allclose(fast.losses, naive.losses, rtol=1e-4, atol=0)
