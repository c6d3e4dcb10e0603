import cv2
import numpy as np
import pytest
from tests.testing.kitti import HEIGHT, WIDTH, projection, write_sequence

from continual_slam.data.files import DatasetFormatError
from continual_slam.data.kitti_depth import kitti_depth_path, read_kitti_depth_png
from continual_slam.data.kitti_odometry import KittiOdometrySequence
from continual_slam.data.kitti_raw import raw_drive

DRIVE_DIR = "2011_09_30_drive_0020_sync"  # sequence 06, raw frame = odometry frame


def depth_values(frame: int) -> np.ndarray:
    """(HEIGHT, WIDTH) uint16 annotated depth: a ramp per frame, 0 (no measurement) on row 0."""
    values = (np.arange(WIDTH)[None].repeat(HEIGHT, 0) * 100 + 256 * (frame + 1)).astype(np.uint16)
    values[0] = 0
    return values


@pytest.fixture
def kitti_06(tmp_path):
    """(root, depth_root) of a 4-frame sequence 06 whose frames 1 and 2 are annotated."""
    root = tmp_path / "odometry"
    write_sequence(
        root,
        camera="image_2",
        calib=f"P2: {projection()}\n",
        speeds="1\n1\n1\n1\n",
        sequence_name="06",
    )
    depth_root = tmp_path / "depth_train"
    folder = depth_root / DRIVE_DIR / "proj_depth" / "groundtruth" / "image_02"
    folder.mkdir(parents=True)
    for frame in (1, 2):
        cv2.imwrite(str(folder / f"{frame:010d}.png"), depth_values(frame))
    return root, depth_root


def test_annotated_depth_is_value_over_256_with_nan_for_no_measurement(kitti_06):
    root, depth_root = kitti_06
    sequence = KittiOdometrySequence(root, "06", depth_root=depth_root)
    assert sequence.has_depth
    depth = sequence.depth_m(2)
    assert depth.shape == (1, HEIGHT, WIDTH) and depth.dtype.is_floating_point
    expected = depth_values(2) / 256.0
    expected[0] = np.nan
    np.testing.assert_allclose(depth[0].numpy(), expected, rtol=1e-6)
    assert np.isnan(depth[0, 0].numpy()).all()
    path = kitti_depth_path(depth_root, raw_drive("06"), 2)
    assert path == depth_root / DRIVE_DIR / "proj_depth/groundtruth/image_02/0000000002.png"
    np.testing.assert_array_equal(read_kitti_depth_png(path), depth[0].numpy())


def test_frame_selection_and_resizing_follow_the_images(kitti_06):
    root, depth_root = kitti_06
    sequence = KittiOdometrySequence(
        root, "06", height=HEIGHT // 2, width=WIDTH // 2, first_frame=1, depth_root=depth_root
    )
    depth = sequence.depth_m(0)  # item 0 is file frame 1
    assert depth.shape == (1, HEIGHT // 2, WIDTH // 2)
    finite = depth[np.isfinite(depth.numpy())].numpy()
    assert set(finite.tolist()) <= set((depth_values(1) / 256.0).ravel().tolist())  # no blending


def test_a_frame_without_annotation_has_no_depth(kitti_06):
    root, depth_root = kitti_06
    sequence = KittiOdometrySequence(root, "06", depth_root=depth_root)
    assert sequence.depth_m(0) is None and sequence.depth_m(3) is None


def test_an_8_bit_png_is_refused_naming_the_file(kitti_06):
    root, depth_root = kitti_06
    path = kitti_depth_path(depth_root, raw_drive("06"), 1)
    cv2.imwrite(str(path), np.full((HEIGHT, WIDTH), 7, np.uint8))
    sequence = KittiOdometrySequence(root, "06", depth_root=depth_root)
    with pytest.raises(DatasetFormatError, match=r"0000000001.png is 8-bit, expected .*16-bit"):
        sequence.depth_m(1)


def test_a_missing_drive_folder_is_named(kitti_06, tmp_path):
    root, _ = kitti_06
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetFormatError, match=f"empty/{DRIVE_DIR}/proj_depth/.* not found"):
        KittiOdometrySequence(root, "06", depth_root=tmp_path / "empty")


def test_annotated_depth_needs_the_colour_camera(tmp_path):
    write_sequence(tmp_path, speeds="1\n1\n1\n1\n", sequence_name="06")  # image_0
    with pytest.raises(ValueError, match="needs camera image_2.*colour cameras only"):
        KittiOdometrySequence(tmp_path, "06", camera="image_0", depth_root=tmp_path)


def test_a_sequence_without_raw_drive_names_depth_root(tmp_path):
    write_sequence(tmp_path, camera="image_2", calib=f"P2: {projection()}\n", speeds="1\n" * 4)
    with pytest.raises(DatasetFormatError, match="depth_root .* sequence '03' has no KITTI raw"):
        KittiOdometrySequence(tmp_path, "03", depth_root=tmp_path)
