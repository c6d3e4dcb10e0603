import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from tests.testing.configs import compose_config
from tests.testing.folder_scene import CX, CY, FX, FY, HEIGHT, WIDTH, write_folder

from continual_slam.data.files import CorruptImageError, DatasetFormatError
from continual_slam.data.folder import FolderScene
from continual_slam.registry import DATASETS


def test_reads_frames_in_name_order_with_times_and_interpolated_speeds(tmp_path):
    poses = "".join(f"1 0 0 0 0 1 0 0 0 0 1 {2.0 * i}\n" for i in range(4))
    scene = FolderScene(write_folder(tmp_path / "drive", poses=poses), poses="poses.txt")
    assert len(scene) == 4 and [p.name for p in scene.image_paths][0] == "cam_0000.png"
    frame = scene[2]
    assert frame.image.shape == (3, HEIGHT, WIDTH) and frame.index == 2
    expected = (np.arange(WIDTH) * 5 + 20) % 256 / 255.0
    np.testing.assert_allclose(frame.image[1, 3].numpy(), expected, atol=1e-6)
    np.testing.assert_allclose(frame.K.numpy(), [[FX, 0, CX], [0, FY, CY], [0, 0, 1]])
    np.testing.assert_allclose(scene.times_s, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(scene.speeds_mps, [0.0, 0.4, 0.8, 1.4])  # linear between rows
    assert frame.timestamp_s == pytest.approx(0.2) and frame.speed_mps == pytest.approx(0.8)
    assert scene.ground_truth_T_world_cam.shape == (4, 4, 4)
    assert scene.ground_truth_T_world_cam[3, 2, 3] == 6.0
    assert scene.speed_source_description == "file (speed.csv, interpolated)"
    assert scene.scene_name == "drive" and scene.environment == "own_camera"
    assert DATASETS.get("folder") is FolderScene


def test_constant_fps_and_speed_and_a_frame_range(tmp_path):
    write_folder(tmp_path, count=6, speed=None)
    (tmp_path / "times.txt").unlink()
    scene = FolderScene(tmp_path, times=None, fps=20, speed=None, speed_mps=5.0, first_frame=1)
    np.testing.assert_allclose(scene.times_s, [0.05, 0.1, 0.15, 0.2, 0.25])
    np.testing.assert_allclose(scene.speeds_mps, 5.0)
    assert scene.speed_source_description == "constant 5.0 m/s"
    assert scene.frame_numbers.tolist() == [1, 2, 3, 4, 5]
    assert scene.ground_truth_T_world_cam is None
    assert scene[0].image[0, 0, 1].item() == pytest.approx(15 / 255)  # file cam_0001.png


def test_intrinsics_follow_resize_and_crop(tmp_path):
    write_folder(tmp_path)
    resized = FolderScene(tmp_path, height=HEIGHT // 2, width=WIDTH * 2)
    # Pixel centres at integers: a resize by s maps u to (u + 0.5) s - 0.5.
    expected = [[2 * FX, 0, (CX + 0.5) * 2 - 0.5], [0, FY / 2, (CY + 0.5) / 2 - 0.5], [0, 0, 1]]
    np.testing.assert_allclose(resized.K.numpy(), expected, rtol=1e-6)
    assert resized[0].image.shape == (3, HEIGHT // 2, WIDTH * 2)
    # crop to a square: the centred 20x20 window starts at x0 = 6, then scales by 1/2
    cropped = FolderScene(tmp_path, height=10, width=10, resize_policy="crop")
    expected = [[FX / 2, 0, (CX - 6 + 0.5) / 2 - 0.5], [0, FY / 2, (CY + 0.5) / 2 - 0.5], [0, 0, 1]]
    np.testing.assert_allclose(cropped.K.numpy(), expected, rtol=1e-6)
    frame = cropped[0]
    assert frame.image.shape == (3, 10, 10)
    # column pair (6, 7) of ramp 5 x -> mean 32.5
    assert frame.image[0, 0, 0].item() == pytest.approx(32.5 / 255, abs=1e-3)


def test_corrupt_images_raise_from_getitem(tmp_path):
    write_folder(tmp_path)
    (tmp_path / "images" / "cam_0001.png").write_bytes(b"not a png")
    cv2.imwrite(str(tmp_path / "images" / "cam_0002.png"), np.zeros((HEIGHT, WIDTH + 1), np.uint8))
    scene = FolderScene(tmp_path)
    assert scene[0].image.shape == (3, HEIGHT, WIDTH)
    with pytest.raises(CorruptImageError, match="cannot decode image .*cam_0001.png"):
        scene[1]
    with pytest.raises(CorruptImageError, match="cam_0002.png is 33x20, the scene's images are"):
        scene[2]


def test_the_config_builds_the_scene(tmp_path):
    write_folder(tmp_path)
    cfg = compose_config("train", ["dataset=folder", f"dataset.root={tmp_path}"])
    scene = instantiate(cfg.dataset)
    assert isinstance(scene, FolderScene) and scene[0].image.shape == (3, 192, 640)


@pytest.mark.parametrize(
    ("files", "message"),
    [
        ({"times": "0\n0.1\n0.2\n"}, r"times.txt has 3 timestamps but there are 4 images"),
        ({"times": "0\n0.1\n0.1\n0.3\n"}, r"times.txt, line 3: timestamps must increase"),
        ({"times": "0\n0.1\nx\n0.3\n"}, r"times.txt, line 3: not a number"),
        ({"speed": "0.05,1\n0.5,1\n"}, r"speed.csv covers 0.050000-0.500000 s, .* 0.000000-"),
        ({"speed": "0,1\n0.25,1\n"}, r"speed.csv covers 0.000000-0.250000 s, .*-0.300000 s"),
        ({"speed": "0,1\n0.2,-1\n0.5,1\n"}, r"speed.csv, line 2: speed must not be negative"),
        (
            {"speed": "timestamp_s,speed_mps\n0,1\n0,1\n0.5,1\n"},
            r"speed.csv, line 3: timestamps must increase",
        ),
        ({"speed": "0.0,8x\n0.2,1\n0.5,1\n"}, r"speed.csv, line 1: '0.0,8x' is neither a header"),
        (
            {"speed": "t,v\n0,1\n0.5,1\n"},
            r"line 1: 't,v' is neither .* lacks timestamp_s, speed_mps",
        ),
        ({"speed": "0,1\n0.2,1,3\n0.5,1\n"}, r"speed.csv, line 2: expected 2 columns"),
        ({"speed": "0,1\n0.2,fast\n0.5,1\n"}, r"speed.csv, line 2: not a number"),
        ({"speed": "0,1\n0.2,nan\n0.5,1\n"}, r"speed.csv, line 2: non-finite value"),
        ({"speed": "timestamp_s,speed_mps\n0,1\n"}, r"speed.csv needs at least two rows"),
        ({"intrinsics": "fx: 1\nfy: 1\ncx: 1\n"}, r"intrinsics.yaml lacks the key\(s\) cy"),
        ({"intrinsics": "fx: a\nfy: 1\ncx: 1\ncy: 1\n"}, r"intrinsics.yaml: fx must be a number"),
        ({"intrinsics": "fx: -1\nfy: 1\ncx: 1\ncy: 1\n"}, r"intrinsics.yaml: fx must be positive"),
        ({"intrinsics": "fx: 1\nfy: 1\ncx: 1\ncy: 1\nwidth: 32\n"}, r"both width and height"),
        ({"intrinsics": "[1, 2]\n"}, r"intrinsics.yaml must map fx, fy, cx, cy to numbers"),
        ({"intrinsics": "fx: [1\n"}, r"intrinsics.yaml is not valid YAML"),
        ({"intrinsics": None}, r"intrinsics file .*intrinsics.yaml not found"),
        (
            {"intrinsics": "fx: 1\nfy: 1\ncx: 1\ncy: 1\nwidth: 64\nheight: 20\n"},
            r"intrinsics.yaml is for 64x20 images, but .*cam_0000.png is 32x20",
        ),
        ({"poses": "1 0 0 0 0 1 0 0 0 0 1 0\n" * 3}, r"poses.txt has 3 poses but .* 4 images"),
        ({"poses": "1 0 0 0 0 1 0 0 0 0 1\n"}, r"poses.txt, line 1: expected 12 number"),
    ],
)
def test_malformed_files_name_the_file_and_line(tmp_path, files, message):
    write_folder(tmp_path, **files)
    with pytest.raises(DatasetFormatError, match=message):
        FolderScene(tmp_path, poses="poses.txt" if "poses" in files else None)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"fps": 10}, r"give times or fps, not both: dataset.times=null dataset.fps="),
        ({"times": None}, r"give times \(a file relative to root\) or a constant fps"),
        ({"fps": -1, "times": None}, r"fps must be positive"),
        ({"speed_mps": 2.0}, r"give speed or speed_mps, not both"),
        ({"speed": None}, r"give speed \(a file relative to root\) or a constant speed_mps"),
        ({"speed": None, "speed_mps": -1.0}, r"speed_mps must be non-negative"),
        ({"first_frame": 4}, r"first_frame 4 outside the sequence's frames 0-3"),
    ],
)
def test_conflicting_options_are_refused(tmp_path, options, message):
    write_folder(tmp_path)
    with pytest.raises(ValueError, match=message):
        FolderScene(tmp_path, **options)


def test_missing_folders_and_images(tmp_path):
    with pytest.raises(DatasetFormatError, match="scene folder .* not found"):
        FolderScene(tmp_path / "nowhere")
    with pytest.raises(DatasetFormatError, match="image folder .*images not found"):
        FolderScene(tmp_path)
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "readme.md").write_text("no frames")
    with pytest.raises(DatasetFormatError, match="no PNG or JPEG images in"):
        FolderScene(tmp_path)


def test_jpeg_frames_are_read(tmp_path):
    write_folder(tmp_path, count=2)
    for path in (tmp_path / "images").glob("*.png"):
        cv2.imwrite(str(path.with_suffix(".JPG")), cv2.imread(str(path)))
        path.unlink()
    scene = FolderScene(tmp_path)
    assert [p.suffix for p in scene.image_paths] == [".JPG", ".JPG"]
    assert torch.all(scene[1].image >= 0) and scene[1].image.shape == (3, HEIGHT, WIDTH)


def test_speed_columns_are_read_by_their_header_names(tmp_path, caplog):
    from continual_slam.data.folder import read_speed_csv

    named = tmp_path / "named.csv"
    named.write_text("speed_mps,note,timestamp_s\n3.0,a,0.0\n4.0,b,0.5\n")
    times_s, speeds_mps = read_speed_csv(named)
    assert times_s.tolist() == [0.0, 0.5] and speeds_mps.tolist() == [3.0, 4.0]
    headerless = tmp_path / "headerless.csv"
    headerless.write_text("0.0,3.0\n0.5,4.0\n")
    with caplog.at_level("WARNING"):
        times_s, speeds_mps = read_speed_csv(headerless)
    assert times_s.tolist() == [0.0, 0.5] and speeds_mps.tolist() == [3.0, 4.0]
    assert "headerless.csv has no header line" in caplog.text
