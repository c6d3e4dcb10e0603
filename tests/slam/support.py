"""A short synthetic loop scene and ground-truth stand-ins for the networks, for SLAM tests.

The stand-ins know each frame by its pixels (images travel as uint8 inside the backend, and the
scene's PNG frames survive that round trip exactly), so they can answer with the ground truth of
whichever frames the backend hands them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial.transform import Rotation
from torch import Tensor, nn

from continual_slam.data.types import Frame
from continual_slam.networks.depth_net import DepthOutput
from continual_slam.networks.pose_net import PoseOutput
from continual_slam.synthetic.dataset import SyntheticSceneDataset
from continual_slam.synthetic.scene import SyntheticScene

# Laps round a 30 m block at 2 Hz without sensor noise or random stops: the first lap takes
# about 68 frames and the second drives past the same places again (revisits 0.05-2.4 m apart).
LOOP_ENVIRONMENT = {
    "name": "slam_test_loop",
    "base": "kitti_like",
    "block_length_m": (30.0, 31.0),
    "street_width_m": (11.0, 11.5),
    "fps": 2.0,
    "time_jitter_s": 0.0,
    "noise_std": 0.0,
    "stop_probability": 0.0,
    "start_from_rest_probability": 0.0,
    "cruise_speed_mps": (8.0, 8.0),
    "stop_duration_s": (0.5, 0.5),
}
LOOP_FRAMES, HEIGHT, WIDTH = 130, 48, 160
FIRST_LAP_FRAMES = 68  # frames before the first revisit (the scene's manifest says so too)


@dataclass
class LoopScene:
    """The rendered scene: frames, ground-truth poses (N, 4, 4), depth (N, 1, H, W) metres (inf:
    sky) and the generator's scene (its city layout gives the true surfaces)."""

    frames: list[Frame]
    T_world_cam: np.ndarray
    depth_m: Tensor
    scene: SyntheticScene
    first_revisit_frame: int

    def near(self, a: int, b: int, radius_m: float = 3.0, max_angle_deg: float = 20.0) -> bool:
        """Ground truth: frames a and b see the same place (close and facing the same way)."""
        T_a, T_b = self.T_world_cam[a], self.T_world_cam[b]
        distance = np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])
        cosine = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
        angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
        return bool(distance < radius_m and angle < max_angle_deg)


def render_loop_scene(cache_dir) -> LoopScene:
    dataset = SyntheticSceneDataset(LOOP_ENVIRONMENT, 0, LOOP_FRAMES, HEIGHT, WIDTH, cache_dir)
    frames = [dataset[i] for i in range(len(dataset))]
    depth = torch.stack([dataset.depth_m(i) for i in range(len(dataset))])
    scene = SyntheticScene(LOOP_ENVIRONMENT, 0, LOOP_FRAMES, HEIGHT, WIDTH)
    return LoopScene(
        frames,
        dataset.ground_truth_T_world_cam,
        depth,
        scene,
        int(dataset.manifest["first_revisit_frame"]),
    )


def pixel_key(image: Tensor) -> bytes:
    """Identity of an image (3, H, W) in [0, 1] by its 8-bit pixels."""
    return (image.detach().cpu().clamp(0, 1) * 255).round().to(torch.uint8).numpy().tobytes()


class _ByPixels(nn.Module):
    def __init__(self, scene: LoopScene) -> None:
        super().__init__()
        self.scene = scene
        self.index = {pixel_key(frame.image): frame.index for frame in scene.frames}
        self.calls = 0

    def frame_of(self, image: Tensor) -> int:
        return self.index[pixel_key(image[0])]


class GroundTruthDepthNet(_ByPixels):
    """DepthNet stand-in: the rendered z-depth of the frame it is shown."""

    def forward(self, image: Tensor) -> DepthOutput:
        self.calls += 1
        depth = self.scene.depth_m[self.frame_of(image)][None].to(image.device)
        return DepthOutput(disparities=[], depth=depth)


class GroundTruthPoseNet(_ByPixels):
    """PoseNet stand-in: the true T_later_earlier of the two frames it is shown."""

    def forward(self, earlier: Tensor, later: Tensor) -> PoseOutput:
        self.calls += 1
        T = self.scene.T_world_cam
        T_later_earlier = np.linalg.inv(T[self.frame_of(later)]) @ T[self.frame_of(earlier)]
        return pose_output(T_later_earlier)


def pose_output(T_later_earlier: np.ndarray) -> PoseOutput:
    """A PoseOutput (B = 1) carrying a given transform (the vectors are not used here)."""
    zeros = torch.zeros(1, 3)
    return PoseOutput(zeros, zeros, torch.as_tensor(T_later_earlier, dtype=torch.float32)[None])


def thumbnail_descriptor(image: Tensor) -> Tensor:
    """(B, 3, H, W) -> (B, 360): a 6 x 20 RGB thumbnail with its mean removed, unit norm (a
    'tiny image' place descriptor, so detection can be tested without ImageNet weights)."""
    thumbnail = F.adaptive_avg_pool2d(image, (6, 20)).flatten(1)
    return F.normalize(thumbnail - thumbnail.mean(dim=1, keepdim=True), dim=1)


def pose(rotvec=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) transform from a rotation vector (rad) and a translation (m)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = translation
    return T


def noisy_steps(
    T_world_cam: np.ndarray, seed: int, yaw_bias_rad: float = 0.005
) -> list[np.ndarray]:
    """Ground-truth odometry steps T_prev_cur with a yaw bias (drift) and random noise."""
    rng = np.random.default_rng(seed)
    steps = []
    for k in range(1, len(T_world_cam)):
        true_step = np.linalg.inv(T_world_cam[k - 1]) @ T_world_cam[k]
        error = pose(rng.normal(0, 0.003, 3) + [0, yaw_bias_rad, 0], rng.normal(0, 0.03, 3))
        steps.append(true_step @ error)
    return steps


def ate_m(gt_T_world_cam: np.ndarray, T_world_cam: np.ndarray) -> float:
    """RMSE of the position error, no alignment (both start at the first camera)."""
    difference = gt_T_world_cam[:, :3, 3] - T_world_cam[:, :3, 3]
    return float(np.sqrt((difference**2).sum(axis=1).mean()))
