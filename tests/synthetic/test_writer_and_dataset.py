import json
import os

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from continual_slam.data.kitti_odometry import KittiOdometrySequence
from continual_slam.registry import DATASETS, UnknownNameError
from continual_slam.synthetic import dataset as synthetic_dataset
from continual_slam.synthetic.dataset import SyntheticSceneDataset, default_cache_dir
from continual_slam.synthetic.scene import SyntheticScene
from continual_slam.synthetic.writer import MANIFEST_NAME, OutputFolderError, write_kitti_scene

# one pytest-xdist worker runs the whole module: its module fixtures render scenes, once
pytestmark = pytest.mark.xdist_group("test_writer_and_dataset")

FRAMES, HEIGHT, WIDTH = 12, 24, 80


@pytest.fixture(scope="module")
def scene():
    return SyntheticScene("kitti_like", 1, FRAMES, HEIGHT, WIDTH)


@pytest.fixture(scope="module")
def written(scene, tmp_path_factory):
    root = tmp_path_factory.mktemp("kitti_root")
    sequence_dir, was_written = write_kitti_scene(scene, root)
    assert was_written
    return root, sequence_dir


def test_layout_on_disk(written, scene):
    root, sequence_dir = written
    assert sequence_dir == root / "sequences" / "01"
    assert sorted(p.name for p in (sequence_dir / "image_2").iterdir())[-1] == "000011.png"
    calib = (sequence_dir / "calib.txt").read_text().split()
    assert calib[0] == "P2:" and len(calib) == 13
    P = np.array(calib[1:], float).reshape(3, 4)
    np.testing.assert_allclose(P[:, :3], scene.K, rtol=1e-9)
    np.testing.assert_allclose(P[:, 3], 0.0)
    times = np.loadtxt(sequence_dir / "times.txt")
    np.testing.assert_allclose(times, scene.times_s, atol=1e-6)
    np.testing.assert_allclose(np.loadtxt(sequence_dir / "speed.txt"), scene.speeds_mps, atol=1e-6)
    poses = np.loadtxt(root / "poses" / "01.txt")
    assert poses.shape == (FRAMES, 12)
    np.testing.assert_allclose(poses.reshape(-1, 3, 4), scene.T_world_cam[:, :3], atol=1e-8)
    depth = np.load(sequence_dir / "depth" / "000003.npy")
    assert depth.dtype == np.float32 and depth.shape == (HEIGHT, WIDTH)
    assert np.isinf(depth).any() and np.isfinite(depth).any()
    manifest = json.loads((sequence_dir / MANIFEST_NAME).read_text())
    assert manifest["environment"] == "kitti_like" and manifest["scene_name"] == "kitti_like_01"


def test_reader_returns_what_was_rendered(written, scene):
    root, _ = written
    sequence = KittiOdometrySequence(root, "01", environment="kitti_like")
    assert len(sequence) == FRAMES and sequence.image_dir.name == "image_2"
    np.testing.assert_allclose(sequence.K.numpy(), scene.K, rtol=1e-6)
    np.testing.assert_allclose(sequence.ground_truth_T_world_cam, scene.T_world_cam, atol=1e-8)
    for index in (0, 7):
        frame, rendered = sequence[index], scene.render(index)
        expected = np.round(rendered.rgb * 255) / 255  # 8-bit PNG
        np.testing.assert_allclose(frame.image.permute(1, 2, 0).numpy(), expected, atol=1e-6)
        assert frame.speed_mps == pytest.approx(scene.speeds_mps[index], abs=1e-6)
        assert frame.timestamp_s == pytest.approx(scene.times_s[index], abs=1e-6)
        np.testing.assert_array_equal(sequence.depth_m(index)[0].numpy(), rendered.depth_m)


def test_second_write_reuses_and_changed_parameters_regenerate(tmp_path, scene):
    root = tmp_path
    sequence_dir, _ = write_kitti_scene(scene, root)
    image = sequence_dir / "image_2" / "000000.png"
    before = image.stat().st_mtime_ns
    assert write_kitti_scene(scene, root) == (sequence_dir, False)
    assert image.stat().st_mtime_ns == before
    longer = SyntheticScene("kitti_like", 1, FRAMES + 2, HEIGHT, WIDTH)
    assert write_kitti_scene(longer, root) == (sequence_dir, True)
    assert len(list((sequence_dir / "image_2").glob("*.png"))) == FRAMES + 2
    assert len(np.loadtxt(root / "poses" / "01.txt")) == FRAMES + 2
    assert not list((root / "sequences").glob(".01.partial*"))


def test_generation_is_deterministic(tmp_path, scene):
    a, _ = write_kitti_scene(scene, tmp_path / "a")
    b, _ = write_kitti_scene(SyntheticScene("kitti_like", 1, FRAMES, HEIGHT, WIDTH), tmp_path / "b")
    for name in ("image_2/000005.png", "depth/000005.npy", "times.txt", "speed.txt", "calib.txt"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (tmp_path / "a/poses/01.txt").read_bytes() == (tmp_path / "b/poses/01.txt").read_bytes()


def test_refuses_to_replace_a_foreign_sequence(tmp_path, scene):
    foreign = tmp_path / "sequences" / "01"
    (foreign / "image_0").mkdir(parents=True)
    with pytest.raises(FileExistsError, match="not written by the synthetic generator"):
        write_kitti_scene(scene, tmp_path)
    _, was_written = write_kitti_scene(scene, tmp_path, overwrite=True)
    assert was_written and not (foreign / "image_0").exists()


def test_unwritable_output_folder_is_a_clear_error(tmp_path, scene):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(OutputFolderError, match="cannot write into output folder .*a_file"):
        write_kitti_scene(scene, blocker / "out")
    if os.geteuid() != 0:  # root ignores permission bits
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(OutputFolderError, match="locked"):
            write_kitti_scene(scene, locked)


def test_synthetic_dataset_caches_and_labels_its_scene(tmp_path, monkeypatch):
    dataset = SyntheticSceneDataset(
        "robotcar_like", scene=2, num_frames=6, height=24, width=32, cache_dir=tmp_path
    )
    assert DATASETS.get("synthetic") is SyntheticSceneDataset
    assert dataset.environment == "robotcar_like" and dataset.scene_name == "robotcar_like_02"
    assert dataset.scene_index == 2 and dataset.manifest["is_loop"] is True
    assert len(dataset) == 6 and dataset[5].image.shape == (3, 24, 32)
    assert dataset.has_depth and dataset.ground_truth_T_world_cam.shape == (6, 4, 4)
    assert str(dataset.root).startswith(str(tmp_path / "robotcar_like"))

    def no_rendering(*args, **kwargs):
        raise AssertionError("a cached scene was rendered again")

    monkeypatch.setattr(synthetic_dataset.SyntheticScene, "render", no_rendering)
    again = SyntheticSceneDataset("robotcar_like", 2, 6, 24, 32, cache_dir=tmp_path)
    assert torch.equal(again[3].image, dataset[3].image)


def test_default_cache_respects_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / "continual_slam" / "synthetic"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert default_cache_dir().parts[-3:] == (".cache", "continual_slam", "synthetic")


def test_hydra_config_builds_the_dataset_with_a_user_environment(repo_root, tmp_path):
    with initialize_config_dir(config_dir=str(repo_root / "conf"), version_base="1.3"):
        cfg = compose(
            config_name="train",
            overrides=[
                "dataset=synthetic",
                "+environment@dataset.environment=snowy_kitti",
                "dataset.num_frames=4",
                "dataset.height=16",
                "dataset.width=48",
                f"dataset.cache_dir={tmp_path}",
            ],
        )
    dataset = instantiate(cfg.dataset)
    assert isinstance(dataset, SyntheticSceneDataset)
    assert dataset.environment == "snowy_kitti" and len(dataset) == 4
    generated_from = dataset.manifest["parameters"]["environment"]
    assert generated_from["lot_colour"] == [0.90, 0.92, 0.95]  # the override reached the world
    assert generated_from["fps"] == 10.0  # and the rest came from its base, kitti_like


def test_png_channels_are_rgb(written, scene):
    _, sequence_dir = written
    bgr = cv2.imread(str(sequence_dir / "image_2" / "000004.png"))
    np.testing.assert_array_equal(bgr[..., ::-1], np.round(scene.render(4).rgb * 255))


def test_bad_requests_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="at least one frame, got num_frames=0"):
        SyntheticScene("kitti_like", 0, 0)
    with pytest.raises(ValueError, match="scene indices start at 0"):
        SyntheticScene("kitti_like", -1, 5)
    with pytest.raises(ValueError, match="at least 8x8"):
        SyntheticScene("kitti_like", 0, 5, height=4, width=64)
    with pytest.raises(UnknownNameError, match="unknown environment 'nowhere'.*Valid names"):
        SyntheticSceneDataset("nowhere", cache_dir=tmp_path)
    assert not any(tmp_path.iterdir())  # nothing half-written
