"""The frames of a scene as the online step receives them."""

from __future__ import annotations

import logging
from dataclasses import dataclass

from torch.utils.data import IterableDataset, get_worker_info

from continual_slam.data.files import CorruptImageError

log = logging.getLogger(__name__)


@dataclass  # not frozen: Lightning moves batches with apply_to_collection
class UnreadableFrame:
    """Stands in for a frame whose image could not be decoded (skipped, warned and counted);
    timestamp_s (s): when it was taken, where known (frames.csv keeps it)."""

    index: int
    reason: str
    timestamp_s: float | None = None


class SceneFrames(IterableDataset):
    """The frames of one scene in order, for a DataLoader with batch_size=None.

    A frame whose image is corrupt (`CorruptImageError`) comes as an UnreadableFrame, so the
    online loop skips it and counts it instead of stopping the scene. With DataLoader workers
    (`adaptation.num_workers`) worker w of n decodes frames w, w + n, ...; the loader takes the
    workers' items in turn, so the frames still arrive in order and each exactly once.
    """

    def __init__(self, scene, first_index: int = 0) -> None:
        self.scene = scene
        self.first_index = first_index

    def __iter__(self):
        worker = get_worker_info()
        offset, stride = (0, 1) if worker is None else (worker.id, worker.num_workers)
        for index in range(self.first_index + offset, len(self.scene), stride):
            try:
                yield self.scene[index]
            except CorruptImageError as error:
                log.warning("skipping frame %d: %s", index, error)
                yield UnreadableFrame(index, str(error), _time_of(self.scene, index))

    def __len__(self) -> int:
        return len(self.scene) - self.first_index


def _time_of(scene, index: int) -> float | None:
    """The scene's `times_s[index]` (s), None where it has no times."""
    times_s = getattr(scene, "times_s", None)
    return None if times_s is None else float(times_s[index])
