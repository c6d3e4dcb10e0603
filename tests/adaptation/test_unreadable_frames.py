"""A corrupt image skips its frame (warned and counted); the scene goes on."""

import logging

from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.data.files import CorruptImageError


class SceneWithCorruptFrames:
    """A toy scene whose frames at `corrupt` raise CorruptImageError like a bad PNG does."""

    def __init__(self, scene, corrupt: set[int]) -> None:
        self.scene, self.corrupt = scene, corrupt
        self.scene_name, self.environment = scene.scene_name, scene.environment

    def __len__(self) -> int:
        return len(self.scene)

    def __getitem__(self, index: int):
        if index in self.corrupt:
            raise CorruptImageError(f"cannot decode image frame_{index:06d}.png")
        return self.scene[index]


def test_corrupt_frames_are_skipped_warned_and_counted(caplog):
    scene = SceneWithCorruptFrames(tiny_scene(num_frames=6), corrupt={2, 4})
    with caplog.at_level(logging.WARNING, logger="continual_slam.lit.online"):
        module = run_scene(make_strategy("expert"), scene, update_cycles=1, min_distance_m=0.0)
    assert module.unreadable_frames == [2, 4]
    assert module.frames_total == 6 and module.frames_used == 4
    frame_indices, poses = module.slam.trajectory()
    assert list(frame_indices) == [0, 1, 3, 5] and len(poses) == 4
    assert "frame_000002.png" in caplog.text and "frame_000004.png" in caplog.text
