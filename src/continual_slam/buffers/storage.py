"""Where replay samples live: in RAM, or as files in a folder (e.g. inside the run's state/).

Storage only holds samples by key; what to keep and what to evict is the buffer policy's job.
"""

from __future__ import annotations

from pathlib import Path

from continual_slam.atomic_io import atomic_torch_save, load_torch_file
from continual_slam.buffers.sample import ReplaySample


class MemoryStorage:
    """Samples in a dict; its state_dict carries the samples themselves."""

    def __init__(self) -> None:
        self._samples: dict[int, ReplaySample] = {}

    def put(self, key: int, sample: ReplaySample) -> None:
        self._samples[key] = sample

    def get(self, key: int) -> ReplaySample:
        return self._samples[key]

    def delete(self, key: int) -> None:
        del self._samples[key]

    def purge(self) -> None:
        """Nothing to clean up in RAM."""

    def state_dict(self) -> dict:
        return {"kind": "memory", "samples": {k: s.to_dict() for k, s in self._samples.items()}}

    def load_state_dict(self, state: dict) -> None:
        if state.get("kind") != "memory":
            raise ValueError(f"expected a memory storage state, got {state.get('kind')!r}")
        self._samples = {int(k): ReplaySample.from_dict(s) for k, s in state["samples"].items()}


class DiskStorage:
    """One file per sample in `folder` (written atomically); only keys travel in the state_dict.

    The folder must outlive the run's state (put it inside `<run>/state/`); samples hold the images
    themselves, so replay never needs the source dataset.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._deleted: set[int] = set()

    def _path(self, key: int) -> Path:
        return self.folder / f"sample_{key:09d}.pt"

    def put(self, key: int, sample: ReplaySample) -> None:
        atomic_torch_save(self._path(key), sample.to_dict())

    def get(self, key: int) -> ReplaySample:
        return ReplaySample.from_dict(load_torch_file(self._path(key), "replay sample file"))

    def delete(self, key: int) -> None:
        # The file stays until the next saved state no longer lists it (see `purge`), so a crash
        # after an eviction can still resume from the previous state.
        self._deleted.add(key)

    def purge(self) -> None:
        """Remove the files of deleted samples; call after a state without them was saved."""
        for key in self._deleted:
            self._path(key).unlink(missing_ok=True)
        self._deleted.clear()

    def state_dict(self) -> dict:
        return {"kind": "disk", "folder": str(self.folder)}

    def load_state_dict(self, state: dict) -> None:
        if state.get("kind") != "disk":
            raise ValueError(f"expected a disk storage state, got {state.get('kind')!r}")
