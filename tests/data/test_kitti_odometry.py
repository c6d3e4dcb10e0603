import numpy as np
import pytest
import torch
from tests.testing.kitti import CX, CY, FX, FY, HEIGHT, WIDTH, projection, write_sequence

from continual_slam.data.kitti_odometry import DatasetFormatError, KittiOdometrySequence
from continual_slam.registry import DATASETS


def test_reads_grayscale_frames_intrinsics_times_and_ground_truth(tmp_path):
    write_sequence(tmp_path, speeds="1\n2\n3\n4\n")
    sequence = KittiOdometrySequence(tmp_path, "03")
    assert len(sequence) == 4 and sequence.image_dir.name == "image_0"
    frame = sequence[2]
    assert frame.image.shape == (3, HEIGHT, WIDTH) and frame.image.dtype == torch.float32
    assert torch.equal(frame.image[0], frame.image[1]) and torch.equal(
        frame.image[1], frame.image[2]
    )
    expected = (np.arange(WIDTH) * 7 + 20) % 256 / 255.0
    np.testing.assert_allclose(frame.image[0, 5].numpy(), expected, atol=1e-6)
    np.testing.assert_allclose(frame.K.numpy(), [[FX, 0, CX], [0, FY, CY], [0, 0, 1]], rtol=1e-6)
    assert frame.timestamp_s == pytest.approx(0.2) and frame.speed_mps == 3.0 and frame.index == 2
    assert sequence.speed_source_description == "file"
    assert sequence.ground_truth_T_world_cam.shape == (4, 4, 4)
    assert sequence.ground_truth_T_world_cam[3, 2, 3] == 3.0
    assert [f.index for f in sequence] == [0, 1, 2, 3]
    assert sequence.environment == "kitti" and sequence.scene_name == "kitti_03"
    assert DATASETS.get("kitti") is KittiOdometrySequence


def test_colour_camera_uses_p2_and_intrinsics_follow_the_configured_size(tmp_path):
    calib = f"P0: {projection(fx=1.0)}\nP2: {projection()}\n"
    write_sequence(tmp_path, camera="image_2", calib=calib, speeds="0\n0\n0\n0\n")
    sequence = KittiOdometrySequence(tmp_path, 3, height=HEIGHT // 2, width=WIDTH * 2)
    frame = sequence[0]
    assert frame.image.shape == (3, HEIGHT // 2, WIDTH * 2)
    # Pixel centres at integers: a resize by s maps u to (u + 0.5) s - 0.5.
    expected = [[2 * FX, 0, (CX + 0.5) * 2 - 0.5], [0, FY / 2, (CY + 0.5) / 2 - 0.5], [0, 0, 1]]
    np.testing.assert_allclose(frame.K.numpy(), expected, rtol=1e-6)
    # BGR on disk (ramp, 255 - ramp, 40) is RGB (40, 255 - ramp, ramp) in memory.
    assert torch.allclose(frame.image[0], torch.full_like(frame.image[0], 40 / 255), atol=1e-6)


def test_speed_from_poses_only_when_asked(tmp_path):
    write_sequence(tmp_path, count=5, step_m=1.2, dt_s=0.1)
    with pytest.raises(DatasetFormatError, match="speed.txt not found.*speed_source='poses'"):
        KittiOdometrySequence(tmp_path, "03")
    sequence = KittiOdometrySequence(tmp_path, "03", speed_source="poses")
    np.testing.assert_allclose(sequence.speeds_mps, 12.0, rtol=1e-9)
    with pytest.raises(ValueError, match="speed_source must be one of file, poses"):
        KittiOdometrySequence(tmp_path, "03", speed_source="oxts?")


def test_frame_range_slices_images_times_speeds_and_ground_truth_alike(tmp_path):
    # positions x = t^2: the central-difference speed differs per frame, so slicing shows
    poses = "".join(f"1 0 0 {(i * 0.1) ** 2:.6f} 0 1 0 0 0 0 1 0\n" for i in range(9))
    write_sequence(tmp_path, count=9, poses=poses)
    full = KittiOdometrySequence(tmp_path, "03", speed_source="poses")
    part = KittiOdometrySequence(
        tmp_path, "03", speed_source="poses", first_frame=2, last_frame=7, stride=2
    )
    assert len(part) == 3 and part.frame_numbers.tolist() == [2, 4, 6]
    assert [path.name for path in part.image_paths] == ["000002.png", "000004.png", "000006.png"]
    np.testing.assert_allclose(part.times_s, full.times_s[[2, 4, 6]])
    np.testing.assert_allclose(part.speeds_mps, full.speeds_mps[[2, 4, 6]])  # from all frames
    np.testing.assert_allclose(part.speeds_mps, [0.4, 0.8, 1.2], rtol=1e-6)
    np.testing.assert_allclose(
        part.ground_truth_T_world_cam, full.ground_truth_T_world_cam[[2, 4, 6]]
    )
    frame = part[1]  # items are numbered within the selection
    assert frame.index == 1 and frame.timestamp_s == pytest.approx(0.4)
    torch.testing.assert_close(frame.image, full[4].image)
    assert part.speed_source_description == "poses (derived from ground truth; not a sensor)"


@pytest.mark.parametrize(
    ("selection", "message"),
    [
        ({"first_frame": 4}, r"first_frame 4 outside the sequence's frames 0-3"),
        ({"first_frame": 2, "last_frame": 1}, r"last_frame 1 must lie in 2-3"),
        ({"last_frame": 4}, r"last_frame 4 must lie in 0-3"),
        ({"stride": 0}, r"stride must be at least 1"),
    ],
)
def test_impossible_frame_ranges_are_refused(tmp_path, selection, message):
    write_sequence(tmp_path, speeds="1\n1\n1\n1\n")
    with pytest.raises(ValueError, match=message):
        KittiOdometrySequence(tmp_path, "03", **selection)


def test_speed_from_poses_needs_ground_truth(tmp_path):
    write_sequence(tmp_path)
    (tmp_path / "poses" / "03.txt").unlink()
    sequence_without_gt = pytest.raises(DatasetFormatError, match="needs ground truth")
    with sequence_without_gt:
        KittiOdometrySequence(tmp_path, "03", speed_source="poses")


@pytest.mark.parametrize(
    ("files", "message"),
    [
        ({"calib": f"P0: {projection()} 7\n"}, r"calib.txt, line 1: row P0 needs 12 numbers"),
        ({"calib": "P0: 1 0 x 0 0 1 0 0 0 0 1 0\n"}, r"calib.txt, line 1: row P0 .*not a number"),
        ({"calib": f"P1: {projection()}\n"}, r"calib.txt has no P0 \(or P2\) row"),
        ({"times": "0\n0.1\n0.2\n"}, r"times.txt has 3 rows but the sequence has 4 images"),
        ({"times": "0\n0.1\n0.1\n0.3\n"}, r"times.txt, line 3: timestamps must increase"),
        ({"times": "0\n0.1\nabc\n0.3\n"}, r"times.txt, line 3: not a number"),
        ({"times": "0 1\n0.1\n0.2\n0.3\n"}, r"times.txt, line 1: expected 1 number"),
        ({"speeds": "1\n2\n3\n"}, r"speed.txt has 3 rows but the sequence has 4 images"),
        ({"speeds": "1\n-2\n3\n4\n"}, r"speed.txt, line 2: speed must not be negative"),
        (
            {"poses": "1 0 0 0 0 1 0 0 0 0 1 0\n" * 3 + "1 0 0 0 0 1 0 0 0 0 1\n"},
            r"03.txt, line 4: expected 12 number\(s\), got 11",
        ),
        ({"poses": "1 0 0 0 0 1 0 0 0 0 1 0\n" * 5}, r"03.txt has 5 poses but .* 4 images"),
    ],
)
def test_malformed_files_name_the_file_and_line(tmp_path, files, message):
    files.setdefault("speeds", "1\n1\n1\n1\n")
    write_sequence(tmp_path, **files)
    with pytest.raises(DatasetFormatError, match=message):
        KittiOdometrySequence(tmp_path, "03")


def test_missing_folders_and_images(tmp_path):
    with pytest.raises(DatasetFormatError, match="sequence folder .*sequences/03 not found"):
        KittiOdometrySequence(tmp_path, "03")
    (tmp_path / "sequences" / "03").mkdir(parents=True)
    with pytest.raises(DatasetFormatError, match="neither image_2/ .* nor image_0/"):
        KittiOdometrySequence(tmp_path, "03")
    (tmp_path / "sequences" / "03" / "image_2").mkdir()
    with pytest.raises(DatasetFormatError, match="no PNG images"):
        KittiOdometrySequence(tmp_path, "03")


def test_depth_is_read_and_resized_without_blending(tmp_path):
    sequence_dir = write_sequence(tmp_path, speeds="1\n1\n1\n1\n")
    (sequence_dir / "depth").mkdir()
    depth = np.full((HEIGHT, WIDTH), 5.0, np.float32)
    depth[:, WIDTH // 2 :] = np.inf
    for i in range(4):
        np.save(sequence_dir / "depth" / f"{i:06d}.npy", depth)
    sequence = KittiOdometrySequence(tmp_path, "03", height=HEIGHT // 2, width=WIDTH // 2)
    resized = sequence.depth_m(1)
    assert resized.shape == (1, HEIGHT // 2, WIDTH // 2)
    assert set(np.unique(resized.numpy()).tolist()) == {5.0, np.inf}  # no blended values
    assert np.isinf(resized[0, :, -1]).all() and (resized[0, :, 0] == 5.0).all()


def test_real_kitti_snippet(shared_data):
    root = shared_data / "kitti_odometry"
    if not root.is_dir():
        pytest.skip(f"KITTI odometry snippet not found at {root}")
    sequence = KittiOdometrySequence(root, "06", height=96, width=320, speed_source="poses")
    assert len(sequence) == 51 and sequence.image_dir.name == "image_0"
    assert tuple(sequence.native_size) == (370, 1226)
    P0 = np.array(
        (root / "sequences/06/calib.txt").read_text().splitlines()[0].split()[1:], float
    ).reshape(3, 4)
    sx, sy = 320 / 1226, 96 / 370
    expected = np.array(
        [
            [P0[0, 0] * sx, 0, (P0[0, 2] + 0.5) * sx - 0.5],
            [0, P0[1, 1] * sy, (P0[1, 2] + 0.5) * sy - 0.5],
            [0, 0, 1],
        ]
    )
    np.testing.assert_allclose(sequence.K.numpy(), expected, rtol=1e-5)
    assert 10.5 < sequence.speeds_mps.mean() < 12.5  # about 11.5 m/s
    assert sequence.speed_source_description.startswith("poses")
    np.testing.assert_allclose(sequence.ground_truth_T_world_cam[0], np.eye(4), atol=1e-5)
    frame = sequence[50]
    assert frame.image.shape == (3, 96, 320)
    assert torch.equal(frame.image[0], frame.image[2]) and frame.image.std() > 0.05
    assert frame.timestamp_s == pytest.approx(float(sequence.times_s[50]))
