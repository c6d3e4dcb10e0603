"""The run's persistent state (theta_i): written atomically after every scene, read to resume.

`<run>/state/strategy.pt` holds the strategy's state_dict (weights, optimisers, replay buffer,
seen environments) and the progress through the stream; `<run>/state/progress.json` repeats the
progress for people. With in-scene checkpoints, `<run>/state/scene_checkpoint.pt` holds the
same plus the unfinished scene's progress (removed once that scene's state is saved).
A write goes to a temporary file in the same folder, is flushed to disk and
then renamed over the old file, so a crash at any moment leaves either the old or the new state.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from continual_slam.atomic_io import atomic_torch_save, atomic_write_bytes, load_torch_file

STATE_FILE = "strategy.pt"
PROGRESS_FILE = "progress.json"
SCENE_CHECKPOINT_FILE = "scene_checkpoint.pt"


@dataclass
class StreamProgress:
    """Which scenes of the stream are done, and the logging step reached."""

    completed_scenes: list[str] = field(default_factory=list)
    logger_step: int = 0


def save_run_state(state_dir: Path, strategy_state: dict, progress: StreamProgress) -> None:
    atomic_torch_save(
        state_dir / STATE_FILE, {"strategy": strategy_state, "progress": asdict(progress)}
    )
    save_progress_file(state_dir, progress)


def save_progress_file(state_dir: Path, progress: StreamProgress) -> None:
    """progress.json alone: written after strategy.pt, and again on resume where a kill
    between the two left it behind (`sync_progress_file`)."""
    atomic_write_bytes(
        Path(state_dir) / PROGRESS_FILE, (json.dumps(asdict(progress), indent=2) + "\n").encode()
    )


def sync_progress_file(state_dir: Path, progress: StreamProgress) -> bool:
    """Rewrite progress.json when it disagrees with `progress` (strategy.pt's); returns
    whether it did."""
    try:
        stale = saved_progress(state_dir) != progress
    except ValueError:  # unreadable: rewritten from the state file
        stale = True
    if stale:
        save_progress_file(state_dir, progress)
    return stale


def saved_progress(state_dir: Path) -> StreamProgress | None:
    """The progress of `state_dir` from progress.json alone (no weights read), or None.

    progress.json is written after strategy.pt, so the state file holds at least these
    scenes; a stale progress.json can only under-report them."""
    path = Path(state_dir) / PROGRESS_FILE
    if not path.is_file():
        return None
    try:
        return StreamProgress(**json.loads(path.read_text()))
    except (ValueError, TypeError) as error:
        raise ValueError(f"{path} is not a continual_slam progress file: {error}") from None


def load_run_state(state_dir: Path) -> tuple[dict, StreamProgress] | None:
    """(strategy state, progress) from `state_dir`, or None when no state was saved there."""
    path = Path(state_dir) / STATE_FILE
    if not path.exists():
        return None
    saved = load_torch_file(path, "run state")
    if not isinstance(saved, dict) or "strategy" not in saved or "progress" not in saved:
        raise ValueError(f"run state {path} is not a continual_slam state file")
    return saved["strategy"], StreamProgress(**saved["progress"])


@dataclass
class SceneCheckpoint:
    """A checkpoint inside the scene that follows `progress.completed_scenes`."""

    strategy_state: dict
    progress: StreamProgress
    scene_folder: str
    module_state: dict


def save_scene_checkpoint(state_dir: Path, checkpoint: SceneCheckpoint) -> None:
    atomic_torch_save(
        Path(state_dir) / SCENE_CHECKPOINT_FILE,
        {
            "strategy": checkpoint.strategy_state,
            "progress": asdict(checkpoint.progress),
            "scene_folder": checkpoint.scene_folder,
            "module": checkpoint.module_state,
        },
    )


def load_scene_checkpoint(state_dir: Path) -> SceneCheckpoint | None:
    """The in-scene checkpoint of `state_dir`, or None when there is none."""
    path = Path(state_dir) / SCENE_CHECKPOINT_FILE
    if not path.exists():
        return None
    saved = load_torch_file(path, "run state")
    keys = {"strategy", "progress", "scene_folder", "module"}
    if not isinstance(saved, dict) or not keys <= set(saved):
        raise ValueError(f"scene checkpoint {path} is not a continual_slam checkpoint")
    return SceneCheckpoint(
        saved["strategy"],
        StreamProgress(**saved["progress"]),
        saved["scene_folder"],
        saved["module"],
    )


def remove_scene_checkpoint(state_dir: Path) -> None:
    (Path(state_dir) / SCENE_CHECKPOINT_FILE).unlink(missing_ok=True)
