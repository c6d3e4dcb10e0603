"""The run's persistent state (theta_i): written atomically after every scene, read to resume.

`<run>/state/strategy.pt` holds the strategy's state_dict (weights, optimisers, replay buffer,
seen environments) and the progress through the stream; `<run>/state/progress.json` repeats the
progress for people. A write goes to a temporary file in the same folder, is flushed to disk and
then renamed over the old file, so a crash at any moment leaves either the old or the new state.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from continual_slam.atomic_io import atomic_torch_save, atomic_write_bytes

STATE_FILE = "strategy.pt"
PROGRESS_FILE = "progress.json"


@dataclass
class StreamProgress:
    """Which scenes of the stream are done, and the logging step reached."""

    completed_scenes: list[str] = field(default_factory=list)
    logger_step: int = 0


def save_run_state(state_dir: Path, strategy_state: dict, progress: StreamProgress) -> None:
    atomic_torch_save(
        state_dir / STATE_FILE, {"strategy": strategy_state, "progress": asdict(progress)}
    )
    atomic_write_bytes(
        state_dir / PROGRESS_FILE, (json.dumps(asdict(progress), indent=2) + "\n").encode()
    )


def load_run_state(state_dir: Path) -> tuple[dict, StreamProgress] | None:
    """(strategy state, progress) from `state_dir`, or None when no state was saved there."""
    path = Path(state_dir) / STATE_FILE
    if not path.exists():
        return None
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        raise ValueError(
            f"run state {path} cannot be read (truncated or foreign): {error}"
        ) from error
    if not isinstance(saved, dict) or "strategy" not in saved or "progress" not in saved:
        raise ValueError(f"run state {path} is not a continual_slam state file")
    return saved["strategy"], StreamProgress(**saved["progress"])
