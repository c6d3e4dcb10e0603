"""The viewer's per-frame pictures, recorded while a scene runs (`outputs.frames=true`)."""

from __future__ import annotations

from pathlib import Path

from continual_slam.adaptation.scene import FrameOutcome, SceneAdaptation
from continual_slam.evaluation.frame_images import write_depth_image, write_frame_image


class FrameImageRecorder:
    """A SceneAdaptation's frame observer: every used frame's input and every new depth map
    into `scene_folder`/frames/ (`continual_slam.evaluation.frame_images`)."""

    def __init__(self, scene_folder: Path) -> None:
        self.scene_folder = Path(scene_folder)
        self._last_depth_index: int | None = None

    def __call__(self, adaptation: SceneAdaptation, outcome: FrameOutcome) -> None:
        if not outcome.used:
            return
        image = adaptation.window[-1].image.permute(1, 2, 0).cpu().numpy()
        write_frame_image(self.scene_folder, outcome.frame_index, image)
        if outcome.depth is not None and outcome.depth[0] != self._last_depth_index:
            index, depth = outcome.depth
            write_depth_image(self.scene_folder, index, depth.cpu().numpy())
            self._last_depth_index = index
