"""The authors' own CL-SLAM networks and weight loader, read in place from the unedited reference
tree (../shared/reference/clslam-4ac27f6), for tests that must build and read files exactly as
their code does. Nothing of theirs is copied: the modules are imported from that tree.

Their ``networks/__init__.py`` and ``depth_pose_prediction.py`` import the whole training stack
(cv2, wandb, datasets, ...), so the network modules are imported one by one under a private
package name, and ``DepthPosePrediction.load_model`` is compiled alone from its source.
"""

from __future__ import annotations

import ast
import importlib
import sys
import types
import warnings
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import pytest
import torch
from torch import Tensor, nn

REFERENCE_TREE = Path(__file__).resolve().parents[2].parent / "shared/reference/clslam-4ac27f6"
_PACKAGE = "_authors_clslam_networks"
MODEL_NAMES = ("depth_encoder", "depth_decoder", "pose_encoder", "pose_decoder")


def _networks_dir() -> Path:
    folder = REFERENCE_TREE / "depth_pose_prediction" / "networks"
    if not folder.is_dir():
        pytest.skip(f"the authors' reference tree is not at {REFERENCE_TREE}")
    return folder


def networks() -> SimpleNamespace:
    """Their ResnetEncoder, DepthDecoder and PoseDecoder classes."""
    if _PACKAGE not in sys.modules:
        package = types.ModuleType(_PACKAGE)
        package.__path__ = [str(_networks_dir())]
        sys.modules[_PACKAGE] = package
    modules: dict[str, ModuleType] = {
        name: importlib.import_module(f"{_PACKAGE}.{name}")
        for name in ("resnet_encoder", "depth_decoder", "pose_decoder")
    }
    return SimpleNamespace(
        ResnetEncoder=modules["resnet_encoder"].ResnetEncoder,
        DepthDecoder=modules["depth_decoder"].DepthDecoder,
        PoseDecoder=modules["pose_decoder"].PoseDecoder,
    )


def build_models() -> dict[str, nn.Module]:
    """The four networks as DepthPosePrediction.__init__ builds them (ResNet-18, random init,
    depth decoder on scales 0-3, pose decoder with num_input_features=1 and
    num_frames_to_predict_for=2)."""
    net = networks()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torchvision's deprecation of resnet18(pretrained)
        depth_encoder = net.ResnetEncoder(18, False)
        pose_encoder = net.ResnetEncoder(18, False, 2)
    return {
        "depth_encoder": depth_encoder,
        "depth_decoder": net.DepthDecoder(depth_encoder.num_ch_encoder, (0, 1, 2, 3)),
        "pose_encoder": pose_encoder,
        "pose_decoder": net.PoseDecoder(
            pose_encoder.num_ch_encoder, num_input_features=1, num_frames_to_predict_for=2
        ),
    }


def save_like_save_model(models: dict[str, nn.Module], folder: Path, height: int, width: int):
    """Write the folder as their ``save_model`` does: ``<name>.pth`` holding the plain state
    dict, encoders with ``height``/``width`` as ``Tensor(height)``/``Tensor(width)`` (tensors
    of that many uninitialised values, not the numbers)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, model in models.items():
        state = model.state_dict()
        if "encoder" in name:
            state["height"] = Tensor(height)
            state["width"] = Tensor(width)
        torch.save(state, folder / f"{name}.pth")
    return folder


def _load_model_function() -> Any:
    source_path = REFERENCE_TREE / "depth_pose_prediction" / "depth_pose_prediction.py"
    if not source_path.is_file():
        pytest.skip(f"the authors' reference tree is not at {REFERENCE_TREE}")
    tree = ast.parse(source_path.read_text(), filename=str(source_path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == "DepthPosePrediction":
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name == "load_model":
                    module = ast.Module(body=[item], type_ignores=[])
                    namespace = {"torch": torch, "nn": nn, "Tensor": Tensor, "Path": Path}
                    exec(compile(module, str(source_path), "exec"), namespace)
                    return namespace["load_model"]
    raise AssertionError(f"{source_path}: DepthPosePrediction.load_model not found")


def load_with_load_model(models: dict[str, nn.Module], folder: Path) -> None:
    """Run their ``DepthPosePrediction.load_model(load_optimizer=False)`` on ``folder``: every
    network's file is filtered to the network's keys, merged into its state dict and loaded with
    ``load_state_dict`` (strict), so a shape mismatch raises as it would for them."""
    predictor = SimpleNamespace(
        models=models, load_weights_folder=Path(folder), device="cpu", is_trained=False
    )
    _load_model_function()(predictor, load_optimizer=False)
    assert predictor.is_trained


@torch.no_grad()
def predict(models: dict[str, nn.Module], earlier: Tensor, later: Tensor):
    """Their forward passes: disparities of ``later`` at scales 0-3 and the pair's first-frame
    (axis_angle, translation), each (B, 3), as their adapt step reads them."""
    disparities = models["depth_decoder"](models["depth_encoder"](later))
    pose_features = [models["pose_encoder"](torch.cat([earlier, later], 1))]
    axis_angle, translation = models["pose_decoder"](pose_features)
    return [disparities[("disp", s)] for s in range(4)], (axis_angle[:, 0, 0], translation[:, 0, 0])
