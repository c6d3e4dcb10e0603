"""Every loader of a saved file reads tensors and plain types only, whatever torch's default:
a crafted pickle is refused by the file's name and its code never runs, also under
TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD=1 (which flips torch.load's default, not an explicit
weights_only=True)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from tests.testing.configs import tiny_pretraining_config

from continual_slam.buffers.storage import DiskStorage
from continual_slam.cli.pretrain import run_pretraining
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.networks.checkpoints import load_weights
from continual_slam.run_state import load_run_state, load_scene_checkpoint


class _RunsCode:
    """Unpickling it calls open(marker, "w"): the marker file exists iff the code ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.fixture(autouse=True)
def _unsafe_default(monkeypatch):
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")


def _craft(path: Path, marker: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"strategy": _RunsCode(marker), "progress": {}}, path)
    return path


def test_the_environment_variable_would_run_the_code_with_torchs_default(tmp_path: Path):
    """The hazard is real: without an explicit weights_only the crafted file runs its code."""
    marker = tmp_path / "ran"
    path = _craft(tmp_path / "file.pt", marker)
    with pytest.warns(UserWarning):
        torch.load(path)
    assert marker.exists()


LOADERS = {
    "run state": (
        "state/strategy.pt",
        lambda path: load_run_state(path.parent),
    ),
    "scene checkpoint": (
        "state/scene_checkpoint.pt",
        lambda path: load_scene_checkpoint(path.parent),
    ),
    "network weights": (
        "weights.pt",
        lambda path: load_weights(path, DepthNet(), PoseNet()),
    ),
    "replay sample": (
        "buffer/sample_000000003.pt",
        lambda path: DiskStorage(path.parent).get(3),
    ),
}


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_a_crafted_pickle_is_refused_by_name_and_its_code_never_runs(tmp_path: Path, loader):
    name, load = LOADERS[loader]
    marker = tmp_path / "ran"
    path = _craft(tmp_path / name, marker)
    with pytest.raises(ValueError, match=str(path.name)):
        load(path)
    assert not marker.exists()


def test_a_pretraining_resume_refuses_a_crafted_checkpoint_by_name(tmp_path: Path):
    cfg = tiny_pretraining_config(epochs=1, resume=True)
    marker = tmp_path / "ran"
    checkpoint = _craft(tmp_path / "run" / "checkpoints" / "last.ckpt", marker)
    with pytest.raises(
        ValueError, match=r"resume: the checkpoint .*checkpoints/last\.ckpt cannot be read"
    ):
        run_pretraining(cfg, tmp_path / "run")
    assert not marker.exists() and checkpoint.exists()
