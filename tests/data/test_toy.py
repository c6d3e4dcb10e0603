import numpy as np
import pytest
import torch

from continual_slam.data import collate_triplets
from continual_slam.data.toy import ToyScene
from continual_slam.data.triplets import SceneTriplets


def test_scene_ground_truth_is_consistent_with_speed_and_time():
    scene = ToyScene(num_frames=12, height=32, width=96, seed=3)
    positions = scene.ground_truth_T_world_cam[:, :3, 3]
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    trapezoid = 0.5 * (scene.speeds_mps[1:] + scene.speeds_mps[:-1]) * np.diff(scene.times_s)
    np.testing.assert_allclose(steps, trapezoid, rtol=1e-3)
    rotations = scene.ground_truth_T_world_cam[:, :3, :3]
    identity = np.broadcast_to(np.eye(3), rotations.shape)
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1), identity, atol=1e-12)


def test_rendered_depth_is_z_depth_of_the_ground_plane():
    scene = ToyScene(num_frames=3, height=32, width=96, seed=0)
    depth = scene.depth_m(0)[0].numpy()
    T = scene.ground_truth_T_world_cam[0]
    v, u = 31, 48  # bottom row, centre: sees the ground
    ray_world = T[:3, :3] @ (np.linalg.inv(scene.K) @ np.array([u, v, 1.0]))
    expected = (1.6 - T[1, 3]) / ray_world[1]
    assert np.isclose(depth[v, u], expected, rtol=1e-6)
    assert np.isinf(depth[0]).any(), "the top row should see some sky"
    image = scene[0].image
    assert image.shape == (3, 32, 96) and image.min() >= 0 and image.max() <= 1


def test_scene_rejects_too_few_frames_and_out_of_range_indices():
    with pytest.raises(ValueError, match="at least 3 frames"):
        ToyScene(num_frames=2)
    with pytest.raises(IndexError):
        ToyScene(num_frames=3, height=8, width=8)[3]


def test_scene_triplets_are_collatable_and_carry_driven_distances():
    scenes = [ToyScene(num_frames=5, height=32, width=96, seed=s) for s in (0, 1)]
    dataset = SceneTriplets(scenes)
    assert len(dataset) == 2 * 3
    batch = collate_triplets([dataset[0], dataset[4]])
    assert batch.target.shape == (2, 3, 32, 96)
    assert batch.K.shape == (2, 3, 3) and batch.distances_m.shape == (2, 2)
    scene = scenes[0]
    expected = (
        0.5 * (scene.speeds_mps[0] + scene.speeds_mps[1]) * (scene.times_s[1] - scene.times_s[0])
    )
    assert torch.isclose(batch.distances_m[0, 0], torch.tensor(expected, dtype=torch.float32))


def test_box_files_mask_dynamic_objects(tmp_path):
    (tmp_path / "000001.txt").write_text("0 0 10 10\n")
    scene = ToyScene(num_frames=4, height=32, width=96, boxes_dir=tmp_path)
    masked, unmasked = SceneTriplets([scene])[0], SceneTriplets([scene])[1]  # targets 1 and 2
    assert masked.valid_mask[0, 0, :10, :10].sum() == 0
    assert masked.valid_mask.sum() == 32 * 96 - 100
    assert unmasked.valid_mask.sum() == 32 * 96
