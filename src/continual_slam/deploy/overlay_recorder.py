"""The overlay video's frames, recorded while a scene runs (`outputs.video=true`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from continual_slam.adaptation.scene import FrameOutcome, SceneAdaptation
from continual_slam.evaluation.overlay import add_overlay_frame, overlay_image


class OverlayRecorder:
    """A SceneAdaptation's frame observer: after every used frame, the frame, the last depth map
    and the path so far (with the ground truth's from the first used frame on, where the scene
    has one) into `scene_folder`/overlay_frames/ (`continual_slam.evaluation.overlay`)."""

    def __init__(self, scene_folder: Path, ground_truth_T_world_cam: np.ndarray | None) -> None:
        self.scene_folder = Path(scene_folder)
        self.ground_truth_T_world_cam = ground_truth_T_world_cam

    def __call__(self, adaptation: SceneAdaptation, outcome: FrameOutcome) -> None:
        if not outcome.used:
            return
        indices, T_world_cam = adaptation.slam.trajectory()
        truth_xz = None
        if self.ground_truth_T_world_cam is not None:
            truth = np.asarray(self.ground_truth_T_world_cam)[indices]
            truth_xz = (np.linalg.inv(truth[0]) @ truth)[:, [0, 2], 3]
        depth = None if outcome.depth is None else outcome.depth[1].numpy()
        image = adaptation.window[-1].image.permute(1, 2, 0).cpu().numpy()
        add_overlay_frame(
            self.scene_folder,
            outcome.frame_index,
            overlay_image(image, depth, T_world_cam[:, [0, 2], 3], truth_xz),
        )
