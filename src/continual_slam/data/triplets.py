"""Training triplets (t-2, t-1, t) from whole scenes, for offline pre-training."""

from __future__ import annotations

from collections.abc import Sequence

from torch.utils.data import Dataset

from continual_slam.data.keyframes import keyframe_indices
from continual_slam.data.types import Frame, Triplet


class SceneTriplets(Dataset):
    """Every run of three consecutive keyframes of every scene, as a Triplet with B = 1.

    With min_distance_m = 0 every frame is a keyframe; above it, keyframes are the frames the
    online loop would use (`keyframe_indices`), so pre-training sees the motion deployment sees.
    Scenes then need `times_s` and `speeds_mps` arrays. Use `collate_triplets` as collate_fn.
    """

    def __init__(self, scenes: Sequence[Sequence[Frame]], min_distance_m: float = 0.0) -> None:
        self.scenes = list(scenes)
        self._index: list[tuple[int, tuple[int, int, int], tuple[float, float] | None]] = []
        for scene_id, scene in enumerate(self.scenes):
            if min_distance_m > 0:
                keyframes, distances = _scene_keyframes(scene, min_distance_m)
            else:
                keyframes, distances = list(range(len(scene))), None
            for k in range(2, len(keyframes)):
                driven = None if distances is None else (distances[k - 1], distances[k])
                self._index.append((scene_id, tuple(keyframes[k - 2 : k + 1]), driven))
        if not self._index:
            raise ValueError("no scene has the three (key)frames a training triplet needs")

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, index: int) -> Triplet:
        scene_id, (a, b, c), distances_m = self._index[index]
        scene = self.scenes[scene_id]
        return Triplet.from_frames(scene[a], scene[b], scene[c], distances_m=distances_m)


def _scene_keyframes(scene, min_distance_m: float) -> tuple[list[int], list[float]]:
    times_s, speeds_mps = getattr(scene, "times_s", None), getattr(scene, "speeds_mps", None)
    if times_s is None or speeds_mps is None:
        raise ValueError(
            f"{type(scene).__name__} has no times_s / speeds_mps arrays, which keyframe "
            "selection (min_distance_m > 0) needs"
        )
    indices, distances_m = keyframe_indices(times_s, speeds_mps, min_distance_m)
    return indices.tolist(), [float(d) for d in distances_m]
