import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from tests.testing.robotcar import (
    CX,
    CY,
    DOWN,
    DT_US,
    EASTING,
    FX,
    FY,
    HEIGHT,
    INS_HEADER,
    LUT,
    NORTHING,
    RGB,
    RTK_HEADER,
    T0_US,
    TRAVERSAL,
    WIDTH,
    constant_rgb,
    frame_times_us,
    gbrg_mosaic,
    identity_lut,
    ins_rows,
    rtk_rows,
    write_traversal,
)

from continual_slam.data.files import CorruptImageError, DatasetFormatError
from continual_slam.data.robotcar import (
    RobotCarScene,
    debayer_gbrg,
    transform_from_xyzrpy,
)
from continual_slam.registry import DATASETS


def scene(root: Path, **kwargs) -> RobotCarScene:
    kwargs.setdefault("rtk_path", "{traversal}/rtk.csv")
    return RobotCarScene(root, TRAVERSAL, **kwargs)


# --- images, intrinsics, times, speed -------------------------------------------------------


def test_debayer_gbrg_recovers_the_colours_of_a_known_image():
    rgb = constant_rgb()
    bgr = debayer_gbrg(gbrg_mosaic(rgb))
    np.testing.assert_array_equal(bgr[..., ::-1], rgb)
    # A smooth image survives bilinear demosaicing away from the border.
    y, x = np.mgrid[0:16, 0:16]
    ramp = np.stack([10 * x + 20, 5 * y + 40, 200 - 6 * x], axis=-1).astype(np.uint8)
    bgr = debayer_gbrg(gbrg_mosaic(ramp))
    np.testing.assert_allclose(bgr[2:-2, 2:-2, ::-1], ramp[2:-2, 2:-2], atol=1)


def test_reads_frames_intrinsics_times_and_speed(tmp_path):
    write_traversal(tmp_path)
    robotcar = scene(tmp_path, rtk_path=None)
    assert len(robotcar) == 6 and robotcar.ground_truth_T_world_cam is None
    frame = robotcar[2]
    assert frame.image.shape == (3, HEIGHT, WIDTH) and frame.image.dtype == torch.float32
    expected = torch.tensor(RGB, dtype=torch.float32)[:, None, None] / 255
    assert torch.allclose(frame.image, expected.expand_as(frame.image), atol=1e-6)
    np.testing.assert_allclose(frame.K.numpy(), [[FX, 0, CX], [0, FY, CY], [0, 0, 1]], rtol=1e-6)
    assert frame.timestamp_s == pytest.approx((T0_US + 2 * DT_US) * 1e-6, abs=1e-6)
    assert frame.speed_mps == pytest.approx(5.0) and frame.index == 2
    np.testing.assert_allclose(np.diff(robotcar.times_s), DT_US * 1e-6, rtol=1e-6)
    assert robotcar.K.dtype == torch.float32 and robotcar.speed_source_description == "ins"
    assert robotcar.environment == "robotcar"
    assert robotcar.scene_name == f"robotcar_{TRAVERSAL}_0-5"
    assert [f.index for f in robotcar] == list(range(6))
    assert DATASETS.get("robotcar") is RobotCarScene


def test_speed_is_the_norm_of_the_interpolated_ned_velocity(tmp_path):
    traversal = write_traversal(tmp_path)
    start_us, end_us = T0_US - 100000, T0_US + 5 * DT_US + 100000
    # velocity_north grows by 1 m/s per second, so linear interpolation is exact.
    rows = ins_rows(start_us, end_us, lambda t: ((t - start_us) * 1e-6, 4.0, -1.0), step_us=30000)
    (traversal / "gps" / "ins.csv").write_text(INS_HEADER + "\n" + rows)
    robotcar = scene(tmp_path, rtk_path=None)
    north = (robotcar.timestamps_us - start_us) * 1e-6
    np.testing.assert_allclose(robotcar.speeds_mps, np.sqrt(north**2 + 16 + 1), rtol=1e-9)


def test_intrinsics_follow_bottom_crop_resize_and_crop_policy(tmp_path):
    write_traversal(tmp_path)
    cropped = scene(tmp_path, rtk_path=None, crop_bottom_px=2)
    assert cropped[0].image.shape == (3, HEIGHT - 2, WIDTH)
    np.testing.assert_allclose(cropped.K.numpy(), [[FX, 0, CX], [0, FY, CY], [0, 0, 1]], rtol=1e-6)
    # Pixel centres at integers: a resize by s maps u to (u + 0.5) s - 0.5.
    resized = scene(tmp_path, rtk_path=None, crop_bottom_px=2, height=3, width=6)
    assert resized[0].image.shape == (3, 3, 6)
    expected = [[FX / 2, 0, (CX + 0.5) / 2 - 0.5], [0, FY / 2, (CY + 0.5) / 2 - 0.5], [0, 0, 1]]
    np.testing.assert_allclose(resized.K.numpy(), expected, rtol=1e-6)
    # "crop" to a square cuts 2 columns left and right of the 8x12 image, then halves it.
    square = scene(tmp_path, rtk_path=None, height=4, width=4, resize_policy="crop")
    expected = [[FX / 2, 0, (CX - 2 + 0.5) / 2 - 0.5], [0, FY / 2, (CY + 0.5) / 2 - 0.5], [0, 0, 1]]
    np.testing.assert_allclose(square.K.numpy(), expected, rtol=1e-6)


def test_identity_lut_changes_nothing_and_a_shifted_lut_shifts(tmp_path):
    traversal = write_traversal(tmp_path)
    rng = np.random.default_rng(0)
    first = traversal / "stereo" / "centre" / f"{T0_US}.png"
    cv2.imwrite(str(first), rng.integers(0, 256, (HEIGHT, WIDTH), dtype=np.uint8))
    plain = scene(tmp_path, rtk_path=None, undistort=False)[0].image
    identity = scene(tmp_path, rtk_path=None, undistort=True)[0].image
    torch.testing.assert_close(identity, plain, atol=1e-6, rtol=0)

    identity_lut(shift_x_px=1.0).tofile(tmp_path / LUT)
    shifted = scene(tmp_path, rtk_path=None, undistort=True)[0].image
    torch.testing.assert_close(shifted[..., :-1], plain[..., 1:], atol=1e-6, rtol=0)
    assert torch.all(shifted[..., -1] == 0)  # sampled outside the image


def test_undistortion_is_optional_without_the_lut(tmp_path):
    write_traversal(tmp_path)
    (tmp_path / LUT).unlink()
    assert scene(tmp_path, rtk_path=None, undistort=False)[0].image.shape == (3, HEIGHT, WIDTH)
    with pytest.raises(DatasetFormatError, match="undistortion table .*lut.bin not found"):
        scene(tmp_path, rtk_path=None, undistort=True)


def test_the_config_builds_a_scene(tmp_path):
    write_traversal(tmp_path)
    cfg = OmegaConf.load(Path(__file__).parents[2] / "conf" / "dataset" / "robotcar.yaml")
    cfg.root, cfg.first_frame, cfg.last_frame, cfg.height, cfg.width = str(tmp_path), 1, 5, 4, 6
    cfg.rtk_path = "{traversal}/rtk.csv"
    robotcar = instantiate(cfg)
    assert isinstance(robotcar, RobotCarScene) and cfg.traversal == TRAVERSAL
    np.testing.assert_array_equal(robotcar.frame_numbers, [1, 3, 5])
    assert robotcar[0].image.shape == (3, 4, 6) and robotcar.ground_truth_T_world_cam.shape[0] == 3


# --- frame selection ----------------------------------------------------------------------------


def test_frame_range_and_stride_select_lines_of_the_timestamps_file(tmp_path):
    traversal = write_traversal(tmp_path, count=10)
    # Images outside the scene may be missing (not downloaded).
    (traversal / "stereo" / "centre" / f"{T0_US}.png").unlink()
    robotcar = scene(tmp_path, first_frame=2, last_frame=8, stride=3)
    np.testing.assert_array_equal(robotcar.frame_numbers, [2, 5, 8])
    np.testing.assert_array_equal(robotcar.timestamps_us, [T0_US + i * DT_US for i in (2, 5, 8)])
    assert [robotcar[i].index for i in range(3)] == [0, 1, 2]
    assert robotcar.scene_name == f"robotcar_{TRAVERSAL}_2-8"
    np.testing.assert_allclose(robotcar.ground_truth_T_world_cam[0], np.eye(4), atol=1e-9)
    np.testing.assert_allclose(robotcar.ground_truth_T_world_cam[1, 2, 3], 5.0 * 3 * DT_US * 1e-6)


# --- ground truth -------------------------------------------------------------------------------


def test_straight_drive_north_moves_along_plus_z_of_the_first_camera(tmp_path):
    write_traversal(tmp_path)
    robotcar = scene(tmp_path)
    T_world_cam = robotcar.ground_truth_T_world_cam
    assert T_world_cam.shape == (6, 4, 4)
    elapsed_s = (robotcar.timestamps_us - robotcar.timestamps_us[0]) * 1e-6
    np.testing.assert_allclose(T_world_cam[:, :3, :3], np.tile(np.eye(3), (6, 1, 1)), atol=1e-9)
    np.testing.assert_allclose(T_world_cam[:, 0, 3], 0.0, atol=1e-6)
    np.testing.assert_allclose(T_world_cam[:, 1, 3], 0.0, atol=1e-6)
    np.testing.assert_allclose(T_world_cam[:, 2, 3], 5.0 * elapsed_s, atol=1e-6)


def test_heading_east_still_drives_along_plus_z(tmp_path):
    def drive_east(t):
        return NORTHING, EASTING + 5.0 * (t - T0_US) * 1e-6, DOWN, 0.0, 0.0, math.pi / 2

    write_traversal(tmp_path, rtk_pose_at=drive_east)
    T_world_cam = scene(tmp_path).ground_truth_T_world_cam
    np.testing.assert_allclose(T_world_cam[-1, :3, 3], [0, 0, 5.0 * 5 * DT_US * 1e-6], atol=1e-6)


def test_turning_right_in_place_swings_the_camera_ahead_of_the_ins(tmp_path):
    # The INS sits 1.7 m behind the camera; the car turns right by 90 deg about the INS between
    # the first frame and the RTK sample before the last frame.
    turned_us = T0_US + 300000

    def turn_right(t):
        yaw = 0.5 * math.pi * np.clip((t - T0_US) / (turned_us - T0_US), 0, 1)
        return NORTHING, EASTING, DOWN, 0.0, 0.0, yaw

    write_traversal(tmp_path, ins_extrinsics="-1.7 0 0 0 0 0\n", rtk_pose_at=turn_right)
    T_world_cam = scene(tmp_path).ground_truth_T_world_cam[-1]
    # Image x is the first camera's right (east), z its forward (north).
    np.testing.assert_allclose(T_world_cam[:3, 3], [1.7, 0, -1.7], atol=1e-6)
    np.testing.assert_allclose(T_world_cam[:3, 2], [1, 0, 0], atol=1e-9)  # now looking east
    np.testing.assert_allclose(T_world_cam[:3, 1], [0, 1, 0], atol=1e-9)  # still upright


def test_camera_extrinsics_map_vehicle_points_into_the_camera(tmp_path):
    # stereo.txt is G_camera_vehicle: yaw +90 deg puts the vehicle's forward on the camera's
    # right, so driving north moves along +x of the camera (which looks to the car's left).
    write_traversal(tmp_path, stereo_extrinsics=f"0 0 0 0 0 {math.pi / 2}\n")
    T_world_cam = scene(tmp_path).ground_truth_T_world_cam[-1]
    np.testing.assert_allclose(T_world_cam[:3, 3], [5.0 * 5 * DT_US * 1e-6, 0, 0], atol=1e-6)


def test_xyzrpy_is_rz_ry_rx_as_in_the_sdk():
    roll, pitch, yaw = 0.3, -0.2, 1.1
    c, s = np.cos, np.sin
    R_x = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    R_y = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    R_z = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    T = transform_from_xyzrpy(np.array([1.0, 2.0, 3.0, roll, pitch, yaw]))
    np.testing.assert_allclose(T[:3, :3], R_z @ R_y @ R_x, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])


# --- errors -------------------------------------------------------------------------------------


def _edit(relative: str, edit):
    def apply(root: Path) -> None:
        path = root / relative
        path.write_text(edit(path.read_text()))

    return apply


def _replace_line(relative: str, line_number: int, text: str):
    def edit(content: str) -> str:
        lines = content.splitlines(keepends=True)
        lines[line_number - 1] = text
        return "".join(lines)

    return _edit(relative, edit)


def _remove(relative: str):
    def apply(root: Path) -> None:
        path = root / relative
        if path.is_dir():
            for child in sorted(path.rglob("*"), reverse=True):
                child.unlink() if child.is_file() else child.rmdir()
            path.rmdir()
        else:
            path.unlink()

    return apply


def _write_image(name: str, image: np.ndarray):
    def apply(root: Path) -> None:
        cv2.imwrite(str(root / TRAVERSAL / "stereo" / "centre" / name), image)

    return apply


def _ins_row(t_us: int, north: str = "3.0") -> str:
    return (
        f"{t_us},INS_SOLUTION_GOOD,51.76,-1.26,110.0,{NORTHING},{EASTING},{DOWN},30U,"
        f"{north},4.0,0.0,0.0,0.0,0.0\n"
    )


TIMES = frame_times_us(6)
STEREO = f"{TRAVERSAL}/stereo.timestamps"
INS = f"{TRAVERSAL}/gps/ins.csv"
RTK = f"{TRAVERSAL}/rtk.csv"
MODEL = "models/stereo_narrow_left.txt"


@pytest.mark.parametrize(
    ("break_it", "message"),
    [
        (_remove(TRAVERSAL), r"traversal folder .*2015-08-12-15-04-18 not found"),
        (_remove(f"{TRAVERSAL}/stereo/centre"), r"image folder .*stereo/centre not found"),
        (_remove(STEREO), r"timestamps file .*stereo.timestamps not found"),
        (_replace_line(STEREO, 2, "123\n"), r"stereo.timestamps, line 2: expected 'timestamp_us"),
        (_replace_line(STEREO, 2, "12x 1\n"), r"stereo.timestamps, line 2: not a 64-bit integer"),
        (
            _replace_line(STEREO, 2, f"{2**63} 1\n"),
            r"stereo.timestamps, line 2: not a 64-bit integer",
        ),
        (
            _replace_line(STEREO, 3, f"{TIMES[1]} 1\n"),
            r"stereo.timestamps, line 3: timestamps must increase",
        ),
        (_remove(f"{TRAVERSAL}/stereo/centre/{TIMES[4]}.png"), r"line 5 places it in chunk 2"),
        (_write_image(f"{T0_US - 7}.png", np.zeros((HEIGHT, WIDTH), np.uint8)), r"not listed in"),
        (_remove(INS), r"ins.csv not found"),
        (
            _replace_line(INS, 1, INS_HEADER.replace(",velocity_down", ",vd") + "\n"),
            r"ins.csv, line 1: missing column\(s\) velocity_down",
        ),
        (_replace_line(INS, 3, _ins_row(TIMES[0] - 80000, "nan")), r"ins.csv, line 3: non-finite"),
        (_replace_line(INS, 3, _ins_row(TIMES[0] - 80000, "x")), r"ins.csv, line 3: not a number"),
        (_replace_line(INS, 3, "1,2,3\n"), r"ins.csv, line 3: 3 fields, the header names 15"),
        (
            _replace_line(INS, 4, _ins_row(TIMES[0] - 100000)),
            r"ins.csv, line 4: timestamps must increase",
        ),
        (
            _edit(INS, lambda text: "\n".join(text.splitlines()[:8]) + "\n"),
            r"ins.csv covers .* but the scene's images span",
        ),
        (_remove(MODEL), r"camera model .*stereo_narrow_left.txt not found"),
        (
            _replace_line(MODEL, 1, "1 2 3\n"),
            r"stereo_narrow_left.txt, line 1: expected 4 finite numbers",
        ),
        (_replace_line(MODEL, 2, "0 0 2 0\n"), r"G_camera_image is not a rigid transform"),
        (
            lambda root: np.zeros(10).tofile(root / LUT),
            r"holds 10 numbers; images of 12x8 need 192",
        ),
        (_remove(RTK), r"rtk.csv not found"),
        (
            _replace_line(RTK, 1, RTK_HEADER.replace(",yaw", "") + "\n"),
            r"rtk.csv, line 1: missing column\(s\) yaw",
        ),
        (
            _replace_line(RTK, 3, rtk_rows([TIMES[0] - 100000], lambda t: (np.nan,) + (0.0,) * 5)),
            r"rtk.csv, line 3: non-finite",
        ),
        (
            _edit(RTK, lambda text: "\n".join(text.splitlines()[:-3]) + "\n"),
            r"rtk.csv covers .* but the scene's images span",
        ),
        (_remove("extrinsics/ins.txt"), r"extrinsics/ins.txt not found"),
        (_replace_line("extrinsics/stereo.txt", 1, "0 0 0\n"), r"stereo.txt, line 1: expected 6"),
    ],
)
def test_broken_files_are_named(tmp_path, break_it, message):
    write_traversal(tmp_path)
    break_it(tmp_path)
    with pytest.raises(DatasetFormatError, match=message):
        scene(tmp_path)


def test_bad_settings_are_rejected(tmp_path):
    write_traversal(tmp_path)
    with pytest.raises(ValueError, match="last_frame 9"):
        scene(tmp_path, last_frame=9)
    with pytest.raises(ValueError, match="crop_bottom_px must lie in 0-7"):
        scene(tmp_path, crop_bottom_px=8)
    with pytest.raises(ValueError, match="resize policy must be one of"):
        scene(tmp_path, height=4, width=4, resize_policy="stretch")


def test_first_image_must_be_a_raw_mosaic(tmp_path):
    write_traversal(tmp_path)
    _write_image(f"{T0_US}.png", constant_rgb())(tmp_path)
    with pytest.raises(CorruptImageError, match=f"{T0_US}.png has 3 channels; expected a raw"):
        scene(tmp_path)


def test_corrupt_images_raise_corrupt_image_error_when_read(tmp_path):
    traversal = write_traversal(tmp_path)
    image_dir = traversal / "stereo" / "centre"
    (image_dir / f"{TIMES[2]}.png").write_bytes(b"not a png")
    _write_image(f"{TIMES[3]}.png", np.zeros((HEIGHT, WIDTH + 2), np.uint8))(tmp_path)
    robotcar = scene(tmp_path)
    assert robotcar[1].image.shape == (3, HEIGHT, WIDTH)
    with pytest.raises(CorruptImageError, match=f"cannot decode image .*{TIMES[2]}.png"):
        robotcar[2]
    with pytest.raises(CorruptImageError, match=f"{TIMES[3]}.png is 14x8, the scene's first"):
        robotcar[3]
