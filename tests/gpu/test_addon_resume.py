"""Every add-on resumed on CUDA: its state saved from a CUDA run loads on the CPU (as the run
folder's state does) and follows the learners back to the GPU for the next scene.

Skipped without a CUDA device; scripts/gpu_check.sh runs it where one is lent (with
CSLAM_PARITY_DEVICE=cpu it runs on the CPU, a check of the module's own code).
"""

from __future__ import annotations

import io
import os

import pytest
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.registry import ADDONS

DEVICE = os.environ.get("CSLAM_PARITY_DEVICE", "cuda")
pytestmark = pytest.mark.skipif(
    DEVICE == "cuda" and not torch.cuda.is_available(),
    reason="no CUDA device (scripts/gpu_check.sh runs these where one is lent)",
)


def _through_a_file(state: dict) -> dict:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, map_location="cpu", weights_only=True)


@pytest.mark.parametrize("addon", ADDONS.names())
def test_an_addon_run_resumes_on_the_device_from_a_state_loaded_on_the_cpu(addon):
    name = f"general+network.{addon}"
    first = make_strategy(name)
    run_scene(first, tiny_scene(num_frames=4), min_distance_m=0.0, device=DEVICE)
    resumed = make_strategy(name)
    resumed.load_state_dict(_through_a_file(first.state_dict()))
    adaptation = run_scene(
        resumed,
        tiny_scene(seed=1, environment="other", num_frames=4),
        index=1,
        min_distance_m=0.0,
        device=DEVICE,
    )
    assert adaptation.frames_used == 4
    assert all(torch.isfinite(p).all() for p in resumed.learners["network"].parameters())
