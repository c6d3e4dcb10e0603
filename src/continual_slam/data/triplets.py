"""Training triplets (t-2, t-1, t) from whole scenes, for offline pre-training."""

from __future__ import annotations

from collections.abc import Sequence

from torch.utils.data import Dataset

from continual_slam.data.types import Frame, Triplet


class SceneTriplets(Dataset):
    """Every run of three consecutive frames of every scene, as a Triplet with B = 1.

    Use `collate_triplets` as the DataLoader's collate_fn.
    """

    def __init__(self, scenes: Sequence[Sequence[Frame]]) -> None:
        self.scenes = list(scenes)
        self._index = [(s, t) for s, scene in enumerate(self.scenes) for t in range(2, len(scene))]
        if not self._index:
            raise ValueError("no scene has the three frames a training triplet needs")

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, index: int) -> Triplet:
        scene_id, t = self._index[index]
        scene = self.scenes[scene_id]
        return Triplet.from_frames(scene[t - 2], scene[t - 1], scene[t])
