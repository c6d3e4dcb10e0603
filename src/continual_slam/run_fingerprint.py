"""A run folder's fingerprint: the settings that change its results, saved with its state.

`<run>/state/fingerprint.json` is written with the run's first saved state (`state/strategy.pt`
or an in-scene checkpoint) and holds every result-changing setting as a flat
`{dotted key: value}` mapping, its SHA-256 digest and the list of its keys. A resume compares
the new settings with it before any work (`check_fingerprint`): other values are refused,
naming the keys, unless forced; a forced resume is recorded in the file's `forced_resumes`
with the next saved state.
What counts as result-changing is the caller's choice (`continual_slam.deploy.fingerprint`
makes it for `python train.py`'s config); this module stores and compares.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.errors import ConfigError
from continual_slam.run_state import SCENE_CHECKPOINT_FILE, STATE_FILE

log = logging.getLogger(__name__)

FINGERPRINT_FILE = "fingerprint.json"


class FingerprintMismatch(ConfigError):
    """A resume whose settings differ from those the run folder's state was made with."""


@dataclass(frozen=True)
class RunFingerprint:
    """`settings`: dotted key (list items by index, `stream.scenes.0.scene`) -> JSON value."""

    settings: Mapping[str, Any]

    @classmethod
    def from_nested(
        cls, values: Mapping[str, Any], neutral: Callable[[str], bool] = lambda key: False
    ) -> RunFingerprint:
        """The fingerprint of nested mappings and lists, leaving out the keys (dotted) for
        which `neutral` is true and everything below them."""
        settings: dict[str, Any] = {}

        def visit(prefix: str, node: Any) -> None:
            if prefix and neutral(prefix):
                return
            if isinstance(node, Mapping) and node:
                for key, value in node.items():
                    visit(f"{prefix}.{key}" if prefix else str(key), value)
            elif isinstance(node, list | tuple) and node:
                for index, value in enumerate(node):
                    visit(f"{prefix}.{index}", value)
            else:
                settings[prefix] = _json_value(node)

        visit("", values)
        return cls(settings)

    @property
    def digest(self) -> str:
        text = json.dumps(dict(self.settings), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def differences(self, other: RunFingerprint) -> dict[str, tuple[Any, Any]]:
        """{key: (this value, the other's)} for every key whose values differ; a key missing
        on one side has the value "(unset)" there."""
        unset = "(unset)"
        keys = sorted(set(self.settings) | set(other.settings))
        return {
            key: (self.settings.get(key, unset), other.settings.get(key, unset))
            for key in keys
            if self.settings.get(key, unset) != other.settings.get(key, unset)
        }


def _json_value(value: Any) -> Any:
    """A leaf as JSON keeps it (an unknown object by its repr), so a saved fingerprint compares
    equal to a freshly made one."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, Mapping | list | tuple):  # empty
        return {} if isinstance(value, Mapping) else []
    return repr(value)


def has_resumable_state(state_dir: Path) -> bool:
    """Whether `state_dir` holds state a run would continue from."""
    state_dir = Path(state_dir)
    return (state_dir / STATE_FILE).exists() or (state_dir / SCENE_CHECKPOINT_FILE).exists()


def load_fingerprint(state_dir: Path) -> dict | None:
    """The saved fingerprint.json of `state_dir` (None: none saved)."""
    path = Path(state_dir) / FINGERPRINT_FILE
    if not path.is_file():
        return None
    try:
        saved = json.loads(path.read_text())
        if not isinstance(saved.get("settings"), dict):
            raise ValueError("no settings")
    except (ValueError, AttributeError) as error:
        raise ValueError(f"{path} is not a continual_slam fingerprint file: {error}") from None
    return saved


def save_fingerprint(
    state_dir: Path, fingerprint: RunFingerprint, forced_resumes: list | None = None
) -> None:
    content = {
        "digest": fingerprint.digest,
        "keys": sorted(fingerprint.settings),
        "settings": dict(sorted(fingerprint.settings.items())),
        "forced_resumes": list(forced_resumes or []),
    }
    atomic_write_bytes(
        Path(state_dir) / FINGERPRINT_FILE, (json.dumps(content, indent=2) + "\n").encode()
    )


@dataclass(frozen=True)
class FingerprintUpdate:
    """What fingerprint.json gets with the run's next saved state."""

    fingerprint: RunFingerprint
    forced_resumes: list = field(default_factory=list)

    def save(self, state_dir: Path) -> None:
        save_fingerprint(state_dir, self.fingerprint, self.forced_resumes)


def check_fingerprint(
    state_dir: Path, fingerprint: RunFingerprint, force: bool = False
) -> FingerprintUpdate | None:
    """Before resuming `state_dir` (reads only): raise FingerprintMismatch, naming the
    differing keys with both values, when its state was made with other settings; returns what
    to save with the next state (None: the saved fingerprint stands).

    A folder without resumable state passes (its run starts over: the fingerprint is saved
    with its first state). With `force` a mismatch passes: the new settings replace the saved
    ones with the next state and the change is appended to `forced_resumes`. State saved
    without a fingerprint (by an older version) passes with a warning and gets this one."""
    state_dir = Path(state_dir)
    if not has_resumable_state(state_dir):
        return FingerprintUpdate(fingerprint)
    saved = load_fingerprint(state_dir)
    if saved is None:
        log.warning(
            "%s was saved without a fingerprint of its settings: resuming unchecked, these "
            "settings are recorded with its next state",
            state_dir,
        )
        return FingerprintUpdate(fingerprint)
    differences = RunFingerprint(saved["settings"]).differences(fingerprint)
    if not differences:
        return None
    listed = "; ".join(
        f"{key} ({_shown(before)} there, {_shown(now)} now)"
        for key, (before, now) in differences.items()
    )
    if not force:
        raise FingerprintMismatch(
            f"{state_dir} was saved with other settings: {listed}. Resume it with the settings "
            "it was made with, start a new run folder, or pass resume=force to continue it "
            "with these settings knowingly"
        )
    log.warning("resume=force: continuing %s with other settings: %s", state_dir, listed)
    change = {"differences": {key: list(values) for key, values in differences.items()}}
    return FingerprintUpdate(fingerprint, [*saved.get("forced_resumes", []), change])


def _shown(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."
