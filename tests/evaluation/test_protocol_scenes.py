"""The protocol's and the main job's scene instances: every replicate's scenes turn, sizes and
replicates as the experiment files state. Poses only (no rendering)."""

import numpy as np
import pytest
from omegaconf import OmegaConf
from tests.testing.configs import compose_config

from continual_slam.evaluation.heading import heading_change_deg
from continual_slam.evaluation.protocol.replicates import replicates, varies
from continual_slam.synthetic.scene import SyntheticScene

MIN_TURN_DEG = 60.0


def _route_poses(scene_cfg: dict):
    """A SyntheticSceneDataset config's ground truth, planned without rendering a frame."""
    assert scene_cfg["_target_"].endswith("SyntheticSceneDataset")
    scene = SyntheticScene(
        scene_cfg["environment"], scene_cfg["scene"], scene_cfg["num_frames"], 32, 96
    )
    return scene.T_world_cam


def test_every_configured_scene_instance_of_the_protocol_turns_60_degrees_or_more():
    cfg = compose_config("train", ["experiment=protocol"])
    listed = len(cfg.protocol.replicate_scenes)
    assert cfg.protocol.replicates == 3 and listed >= 3
    turns = {}
    for replicate in replicates(cfg, count=listed):
        for scene_cfg in replicate.scene_cfgs.values():
            key = (scene_cfg["environment"]["name"], scene_cfg["scene"])
            turns[key] = heading_change_deg(_route_poses(scene_cfg))
    straight = {key: round(turn) for key, turn in turns.items() if turn < MIN_TURN_DEG}
    assert not straight, f"scene instances turning less than {MIN_TURN_DEG} deg: {straight}"
    # within a replicate the two scenes of an environment are different instances
    for replicate in replicates(cfg, count=listed):
        assert replicate.overrides["k1"] != replicate.overrides["k2"]
        assert replicate.overrides["r1"] != replicate.overrides["r2"]


def corners(T_world_cam, min_turn_deg: float = MIN_TURN_DEG, within_m: float = 40.0) -> int:
    """How many times the heading turns by `min_turn_deg` or more within `within_m` of driving
    (each turn counted once: the next one is looked for after it)."""
    xz = T_world_cam[:, [0, 2], 3]
    forward = T_world_cam[:, [0, 2], 2]
    heading = np.degrees(np.unwrap(np.arctan2(forward[:, 0], forward[:, 1])))
    driven = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xz, axis=0), axis=1))])
    count, start = 0, 0
    while start < len(driven):
        end = int(np.searchsorted(driven, driven[start] + within_m))
        if np.ptp(heading[start : max(end, start + 1)]) >= min_turn_deg:
            count, start = count + 1, end
        else:
            start += 1
    return count


def test_every_scene_instance_of_the_long_protocol_is_220_to_300_m_with_three_corners():
    cfg = compose_config("train", ["experiment=protocol_long"])
    assert (cfg.stream.num_frames, cfg.protocol.replicates) == (500, 3)
    assert list(cfg.protocol.segment_lengths_m) == [100, 200]
    assert cfg.protocol.ablation.replicates == 0
    listed = len(cfg.protocol.replicate_scenes)
    measured = {}
    for replicate in replicates(cfg, count=listed):
        assert replicate.overrides["k1"] != replicate.overrides["k2"]
        for scene_cfg in replicate.scene_cfgs.values():
            key = (scene_cfg["environment"]["name"], scene_cfg["scene"])
            poses = _route_poses(scene_cfg)
            length_m = float(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum())
            measured[key] = (round(length_m), corners(poses))
    wrong = {k: v for k, v in measured.items() if not (220 <= v[0] <= 300 and v[1] >= 3)}
    assert not wrong, f"scene instances outside 220-300 m or with under 3 corners: {wrong}"


def test_the_default_size_and_the_48x160_variant():
    cfg = compose_config("train", ["experiment=protocol"])
    assert (cfg.stream.height, cfg.stream.width, cfg.stream.num_frames) == (32, 96, 100)
    assert cfg.protocol.ablation.replicates == 1
    large = compose_config("train", ["experiment=protocol_48x160"])
    assert (large.stream.height, large.stream.width, large.stream.num_frames) == (48, 160, 100)
    assert large.protocol.replicate_scenes == cfg.protocol.replicate_scenes
    assert replicates(large)[1].scene_cfgs["k1"]["height"] == 48


@pytest.mark.parametrize(
    ("experiment", "count", "vary"),
    [
        ("protocol_smoke", 2, "scenes and seed"),
    ],
)
def test_the_smoke_protocol_replicates_scenes_and_seeds(experiment, count, vary):
    cfg = compose_config("train", [f"experiment={experiment}"])
    reps = replicates(cfg)
    assert len(reps) == count and varies(cfg.protocol) == vary
    assert [r.seed for r in reps] == [cfg.seed + r for r in range(count)]
    assert reps[0].scene_cfgs["k1"]["scene"] != reps[1].scene_cfgs["k1"]["scene"]


def test_every_scene_of_the_main_job_drives_30_m_and_turns():
    """The default stream (the main job): every deployment scene drives 30 m or more and turns
    60 degrees or more."""
    from continual_slam.evaluation.kitti_metric import path_distances_m

    cfg = compose_config("train", [])
    assert len(cfg.stream.scenes) == 4
    for scene_cfg in cfg.stream.scenes:
        poses = _route_poses(OmegaConf.to_container(scene_cfg, resolve=True))
        assert path_distances_m(poses)[-1] >= 30.0, scene_cfg.environment.name
        assert heading_change_deg(poses) >= MIN_TURN_DEG, scene_cfg.environment.name
