"""Reading and strict loading of state dicts, the ground every weight format stands on.

Every loader here checks a whole state dict against the module before it changes any weight,
and refuses missing keys, unexpected keys and shape mismatches with a ValueError naming the file
and the keys. Nothing is skipped silently. The formats themselves (the authors' CL-SLAM folders,
Monodepth2 folders, this project's file) are in `continual_slam.networks.checkpoints`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from torch import Tensor, nn

from continual_slam.atomic_io import load_torch_file

MAX_LISTED = 10  # keys named in an error message


Rename = Callable[[str], str]


def identity_key(key: str) -> str:
    return key


def torch_load(path: Path) -> Any:
    """A weights file's contents (`continual_slam.atomic_io.load_torch_file`)."""
    return load_torch_file(path, "checkpoint file")


def read_state_dict(path: str | Path) -> dict[str, Any]:
    """Read a plain state dict from ``path`` on the CPU (tensors only, no pickled code)."""
    path = Path(path)
    obj = torch_load(path)
    if not isinstance(obj, Mapping):
        raise ValueError(f"{path}: expected a state dict, found {type(obj).__name__}")
    return dict(obj)


def listed_keys(keys: list[str]) -> str:
    shown = ", ".join(keys[:MAX_LISTED])
    more = len(keys) - MAX_LISTED
    return f"{shown}, ... and {more} more" if more > 0 else shown


def match_state_dict(
    module: nn.Module, state_dict: Mapping[str, Any], source: str, rename: Rename = identity_key
) -> dict[str, Tensor]:
    """Return ``state_dict`` under the module's key names, or raise ValueError on any mismatch.

    ``rename`` maps a module key to its name in the checkpoint; messages use checkpoint names.
    Only ``num_batches_tracked`` may be absent (pre-1.0 torchvision files lack it); the module
    keeps its own value then.
    """
    own = module.state_dict()
    module_key = {rename(k): k for k in own}
    problems = []
    missing = [
        ck
        for ck, mk in module_key.items()
        if ck not in state_dict and not mk.endswith("num_batches_tracked")
    ]
    unexpected = sorted(str(k) for k in state_dict if k not in module_key)
    if missing:
        problems.append(f"missing keys: {listed_keys(missing)}")
    if unexpected:
        problems.append(f"unexpected keys: {listed_keys(unexpected)}")
    matched = {}
    for ck, mk in module_key.items():
        if ck not in state_dict:
            matched[mk] = own[mk]
            continue
        value = state_dict[ck]
        if not isinstance(value, Tensor):
            problems.append(f"{ck} is a {type(value).__name__}, not a tensor")
        elif value.shape != own[mk].shape:
            problems.append(
                f"shape mismatch for {ck}: checkpoint {tuple(value.shape)} "
                f"vs model {tuple(own[mk].shape)}"
            )
        else:
            matched[mk] = value
    if problems:
        raise ValueError(f"{source}: " + "; ".join(problems))
    return matched


def load_state_dict_strict(
    module: nn.Module, state_dict: Mapping[str, Any], source: str, rename: Rename = identity_key
) -> None:
    """Load ``state_dict`` into ``module`` strictly; ``source`` names the file in errors."""
    module.load_state_dict(match_state_dict(module, state_dict, source, rename), strict=True)


Adapt = Callable[[dict[str, Any], Path], dict[str, Any]]


def unchanged(state: dict[str, Any], path: Path) -> dict[str, Any]:
    return state


def load_files_checked(
    folder: str | Path, layout: list[tuple[str, nn.Module, Rename, set[str], Adapt]]
) -> None:
    """Read and check every (file name, module, rename, ignored keys, adapt) entry, then load
    them all. ``adapt`` turns the file's state dict into the module's layout (or raises)."""
    folder = Path(folder)
    matched = []
    for filename, module, rename, ignored, adapt in layout:
        path = folder / filename
        state = {k: v for k, v in read_state_dict(path).items() if k not in ignored}
        state = adapt(state, path)
        matched.append((module, match_state_dict(module, state, str(path), rename)))
    for module, state in matched:
        module.load_state_dict(state, strict=True)
