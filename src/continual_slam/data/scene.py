"""What every scene loader shares: index checks, iteration and turning an image into a Frame."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import Dataset

from continual_slam.data.types import Frame


class SceneDataset(Dataset):
    """Base of the scene loaders; items are Frames in frame order.

    A subclass sets `K` (3, 3) at the output size, `times_s` and `speeds_mps` (N,) and defines
    `__len__` and `__getitem__`, which checks the index with `position` and builds the Frame with
    `make_frame`.
    """

    K: Tensor
    times_s: np.ndarray
    speeds_mps: np.ndarray

    def position(self, index: int) -> int:
        """`index` in [0, len) (negative indices count from the end); IndexError outside."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame {index} outside the scene's {len(self)} frames")
        return index % len(self)

    def make_frame(self, index: int, image: np.ndarray, valid_mask: Tensor | None = None) -> Frame:
        """The Frame of position `index` from its (H, W, 3) float RGB image at the output size."""
        return Frame(
            image=torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).clamp(0, 1),
            K=self.K.clone(),
            timestamp_s=float(self.times_s[index]),
            speed_mps=float(self.speeds_mps[index]),
            index=index,
            valid_mask=valid_mask,
        )

    def __iter__(self):
        for index in range(len(self)):
            yield self[index]
