"""Weight formats: the authors' CL-SLAM folders, Monodepth2 folders, and this project's own
single-file format, imported into and exported from DepthNet and PoseNet.

Every loader maps the foreign key names onto this project's modules and checks all files before
it changes any weights (`continual_slam.networks.state_dicts`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor, nn

from continual_slam.atomic_io import atomic_torch_save
from continual_slam.errors import InputFileError
from continual_slam.networks.state_dicts import (
    Rename,
    identity_key,
    load_files_checked,
    match_state_dict,
    torch_load,
    unchanged,
)

if TYPE_CHECKING:
    from continual_slam.networks.depth_net import DepthNet
    from continual_slam.networks.pose_net import PoseNet

WEIGHTS_FORMAT = "continual_slam.weights"
WEIGHTS_VERSION = 1

# --- CL-SLAM (authors' release): encoders under "resnet.", decoders with named submodules. ---

_CLSLAM_ENCODER_JUNK = {"height", "width", "resnet.fc.weight", "resnet.fc.bias"}
# The authors build their pose decoder with num_frames_to_predict_for=2, so its last 1x1
# convolution has 2 x 6 output channels; their code only ever reads the first frame's 6
# (axis_angle[:, 0], translation[:, 0]), which are this project's 6.
CLSLAM_POSE_FRAMES = 2
_POSE_VALUES = 6


def _clslam_depth_decoder_key(key: str) -> str:
    return key.removeprefix("convs.")


def _clslam_pose_decoder_from_release(state: dict[str, Any], path: Path) -> dict[str, Any]:
    """Keep channels 0-5 of the release's 12-channel ``pose_2``, after checking it has 12."""
    channels = CLSLAM_POSE_FRAMES * _POSE_VALUES
    state = dict(state)
    for key in ("pose_2.weight", "pose_2.bias"):
        value = state.get(key)
        if not isinstance(value, Tensor):
            continue  # missing or not a tensor: reported with every other problem
        if value.ndim == 0 or value.shape[0] != channels:
            raise ValueError(
                f"{path}: {key} has shape {tuple(value.shape)}; the authors' layout has "
                f"{channels} output channels ({CLSLAM_POSE_FRAMES} frames x {_POSE_VALUES}, "
                "their PoseDecoder's num_frames_to_predict_for=2), of which 0-5 are read"
            )
        state[key] = value[:_POSE_VALUES]
    return state


def _clslam_pose_decoder_to_release(state: dict[str, Tensor]) -> dict[str, Tensor]:
    """``pose_2`` padded to the release's 12 channels: 0-5 ours, 6-11 zero (never read)."""
    state = dict(state)
    for key in ("pose_2.weight", "pose_2.bias"):
        value = state[key]
        padding = value.new_zeros(((CLSLAM_POSE_FRAMES - 1) * _POSE_VALUES, *value.shape[1:]))
        state[key] = torch.cat([value, padding])
    return state


def load_clslam_weights(folder: str | Path, depth_net: DepthNet, pose_net: PoseNet) -> None:
    """Load the authors' released CL-SLAM folder (depth_/pose_ encoder/decoder .pth files).

    Their unused ``resnet.fc`` weights and the ``height``/``width`` tensors are ignored, as is
    ``optimizer.pth``. Their pose decoder predicts two frames (12 channels in ``pose_2``); the
    first frame's 6 channels, the only ones their code reads, are loaded.
    """
    load_files_checked(
        folder,
        [
            ("depth_encoder.pth", depth_net.encoder, identity_key, _CLSLAM_ENCODER_JUNK, unchanged),
            (
                "depth_decoder.pth",
                depth_net.decoder,
                _clslam_depth_decoder_key,
                set(),
                unchanged,
            ),
            ("pose_encoder.pth", pose_net.encoder, identity_key, _CLSLAM_ENCODER_JUNK, unchanged),
            (
                "pose_decoder.pth",
                pose_net.decoder,
                identity_key,
                set(),
                _clslam_pose_decoder_from_release,
            ),
        ],
    )


def to_clslam_state_dicts(depth_net: DepthNet, pose_net: PoseNet) -> dict[str, dict[str, Tensor]]:
    """State dicts in the CL-SLAM layout, keyed by file name.

    ``pose_2`` has the release's 12 output channels (channels 6-11 zero, see
    :func:`load_clslam_weights`), so the authors' strict ``load_model`` accepts the files.
    The other tensors share the nets' storage.
    """
    return {
        "depth_encoder.pth": depth_net.encoder.state_dict(),
        "depth_decoder.pth": _renamed(depth_net.decoder, _clslam_depth_decoder_key),
        "pose_encoder.pth": pose_net.encoder.state_dict(),
        "pose_decoder.pth": _clslam_pose_decoder_to_release(pose_net.decoder.state_dict()),
    }


def save_clslam_weights(folder: str | Path, depth_net: DepthNet, pose_net: PoseNet) -> None:
    """Write the four CL-SLAM files of :func:`to_clslam_state_dicts` into ``folder`` (created
    if missing), each atomically. No ``optimizer.pth``: the authors' loader then starts a fresh
    optimiser, as it does for any folder without one."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for filename, state in to_clslam_state_dicts(depth_net, pose_net).items():
        atomic_torch_save(folder / filename, state)


# --- Monodepth2: encoder under "encoder.", decoders as nn.ModuleList entries. ---

_MONODEPTH2_ENCODER_EXTRAS = {
    "height",
    "width",
    "use_stereo",
    "encoder.fc.weight",
    "encoder.fc.bias",
}
_UPCONV = re.compile(r"convs\.upconv_(\d)_(\d)\.(.+)")
_DISPCONV = re.compile(r"convs\.dispconv_(\d)\.(.+)")
_MONODEPTH2_POSE_INDEX = {"squeeze": 0, "pose_0": 1, "pose_1": 2, "pose_2": 3}


def _monodepth2_encoder_key(key: str) -> str:
    return "encoder." + key.removeprefix("resnet.")


def _monodepth2_depth_decoder_key(key: str) -> str:
    # Monodepth2 lists its convs as upconv (4,0), (4,1), (3,0), ... (0,1), then dispconv 0..3.
    if m := _UPCONV.fullmatch(key):
        level, j, rest = int(m[1]), int(m[2]), m[3]
        return f"decoder.{2 * (4 - level) + j}.{rest}"
    if m := _DISPCONV.fullmatch(key):
        return f"decoder.{10 + int(m[1])}.{m[2]}"
    raise KeyError(f"no Monodepth2 name for depth decoder key {key}")


def _monodepth2_pose_decoder_key(key: str) -> str:
    name, param = key.split(".", 1)
    return f"net.{_MONODEPTH2_POSE_INDEX[name]}.{param}"


def load_monodepth2_weights(
    folder: str | Path, depth_net: DepthNet, pose_net: PoseNet | None = None
) -> None:
    """Load a Monodepth2 model folder: encoder.pth and depth.pth, plus pose_encoder.pth and
    pose.pth (its "separate_resnet" pose model) when ``pose_net`` is given.

    The extras ``height``, ``width``, ``use_stereo`` and the unused ``encoder.fc`` are ignored.
    """
    layout = [
        (
            "encoder.pth",
            depth_net.encoder,
            _monodepth2_encoder_key,
            _MONODEPTH2_ENCODER_EXTRAS,
            unchanged,
        ),
        ("depth.pth", depth_net.decoder, _monodepth2_depth_decoder_key, set(), unchanged),
    ]
    if pose_net is not None:
        layout += [
            (
                "pose_encoder.pth",
                pose_net.encoder,
                _monodepth2_encoder_key,
                _MONODEPTH2_ENCODER_EXTRAS,
                unchanged,
            ),
            ("pose.pth", pose_net.decoder, _monodepth2_pose_decoder_key, set(), unchanged),
        ]
    load_files_checked(folder, layout)


def to_monodepth2_state_dicts(
    depth_net: DepthNet,
    pose_net: PoseNet | None = None,
    image_size: tuple[int, int] | None = None,
) -> dict[str, dict[str, Any]]:
    """State dicts in the Monodepth2 layout, keyed by file name.

    ``image_size`` (H, W) adds the ``height``/``width``/``use_stereo`` entries that Monodepth2's
    own scripts read from encoder.pth.
    """
    encoder = _renamed(depth_net.encoder, _monodepth2_encoder_key)
    if image_size is not None:
        encoder.update(height=int(image_size[0]), width=int(image_size[1]), use_stereo=False)
    files: dict[str, dict[str, Any]] = {
        "encoder.pth": encoder,
        "depth.pth": _renamed(depth_net.decoder, _monodepth2_depth_decoder_key),
    }
    if pose_net is not None:
        files["pose_encoder.pth"] = _renamed(pose_net.encoder, _monodepth2_encoder_key)
        files["pose.pth"] = _renamed(pose_net.decoder, _monodepth2_pose_decoder_key)
    return files


def _renamed(module: nn.Module, rename: Rename) -> dict[str, Any]:
    return {rename(k): v for k, v in module.state_dict().items()}


# --- This project's own format: one file holding both networks and free-form metadata. ---


def save_weights(
    path: str | Path,
    depth_net: DepthNet,
    pose_net: PoseNet,
    metadata: dict[str, Any] | None = None,
) -> None:
    """Write both networks to ``path`` atomically (temp file in the same folder, then rename).

    ``metadata`` must hold plain values (str, int, float, bool, None, lists, dicts, tensors) so
    that it loads with ``weights_only=True``.
    """
    path = Path(path)
    payload = {
        "format": WEIGHTS_FORMAT,
        "version": WEIGHTS_VERSION,
        "depth_net": depth_net.state_dict(),
        "pose_net": pose_net.state_dict(),
        "metadata": dict(metadata or {}),
    }
    atomic_torch_save(path, payload)


def read_weights_file(path: str | Path) -> dict[str, Any]:
    """The contents of a file written by :func:`save_weights` (format tag, version, the two
    state dicts and the metadata), checked; InputFileError naming the file otherwise."""
    path = Path(path)
    obj = torch_load(path)
    if not isinstance(obj, Mapping) or obj.get("format") != WEIGHTS_FORMAT:
        raise InputFileError(
            f"{path}: not a {WEIGHTS_FORMAT} file (format tag missing or different)"
        )
    if obj.get("version") != WEIGHTS_VERSION:
        raise InputFileError(
            f"{path}: unsupported {WEIGHTS_FORMAT} version {obj.get('version')!r} "
            f"(this code reads version {WEIGHTS_VERSION})"
        )
    for entry in ("depth_net", "pose_net", "metadata"):
        if not isinstance(obj.get(entry), Mapping):
            raise InputFileError(f"{path}: entry {entry!r} is missing or not a dict")
    return dict(obj)


def load_weights(path: str | Path, depth_net: DepthNet, pose_net: PoseNet) -> dict[str, Any]:
    """Load a file written by :func:`save_weights` into both nets; returns its metadata."""
    path = Path(path)
    obj = read_weights_file(path)
    depth_state = match_state_dict(depth_net, obj["depth_net"], f"{path} [depth_net]")
    pose_state = match_state_dict(pose_net, obj["pose_net"], f"{path} [pose_net]")
    depth_net.load_state_dict(depth_state, strict=True)
    pose_net.load_state_dict(pose_state, strict=True)
    return dict(obj["metadata"])
