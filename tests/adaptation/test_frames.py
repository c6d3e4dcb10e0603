"""SceneFrames feeds a scene's frames in order, exactly once, with or without loader workers."""

import pytest
from tests.testing.engine import tiny_scene
from torch.utils.data import DataLoader

from continual_slam.adaptation.frames import SceneFrames


@pytest.mark.parametrize(("num_workers", "first_index"), [(2, 0), (3, 2)])
def test_frames_arrive_in_order_once_each(num_workers, first_index):
    scene = tiny_scene(num_frames=7)
    frames = SceneFrames(scene, first_index)
    loader = DataLoader(frames, batch_size=None, num_workers=num_workers)
    indices = [frame.index for frame in loader]
    assert indices == list(range(first_index, 7)) and len(frames) == len(indices)
