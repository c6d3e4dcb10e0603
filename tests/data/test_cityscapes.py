import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from tests.testing.cityscapes import (
    DT_NS,
    FIRST_NS,
    FX,
    FY,
    NATIVE_HEIGHT,
    NATIVE_WIDTH,
    U0,
    V0,
    native_image_bgr,
    speed_mps,
    write_snippet,
)

from continual_slam.data.cityscapes import CityscapesSequences, CityscapesSnippet
from continual_slam.data.files import CorruptImageError, DatasetFormatError
from continual_slam.data.triplets import SceneTriplets
from continual_slam.registry import DATASETS


def _snippet(root: Path, **kwargs) -> CityscapesSnippet:
    return CityscapesSnippet(root, "train", "aachen", "000000", **kwargs)


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}


def test_reads_frames_speeds_times_and_intrinsics_of_a_snippet(tmp_path: Path):
    write_snippet(tmp_path, frame_numbers=range(3, 8))
    before = _tree(tmp_path)
    snippet = _snippet(tmp_path, crop_bottom_fraction=0.0)
    assert len(snippet) == 5 and snippet.frame_numbers == [3, 4, 5, 6, 7]
    frame = snippet[2]
    assert frame.image.shape == (3, NATIVE_HEIGHT, NATIVE_WIDTH) and frame.valid_mask is None
    expected_blue = native_image_bgr(5)[:, 0, 0] / 255.0
    np.testing.assert_allclose(frame.image[2, :, 0].numpy(), expected_blue, atol=1e-6)
    np.testing.assert_allclose(frame.K.numpy(), [[FX, 0, U0], [0, FY, V0], [0, 0, 1]])
    assert frame.K.dtype == torch.float32 and frame.index == 2
    assert frame.speed_mps == speed_mps(5)
    assert frame.timestamp_s == pytest.approx(2 * DT_NS / 1e9, abs=1e-12)
    np.testing.assert_array_equal(snippet.timestamps_ns, FIRST_NS + DT_NS * np.arange(5))
    assert snippet.times_s[0] == 0.0 and snippet.ground_truth_T_world_cam is None
    assert snippet.speed_source_description == "vehicle"
    assert snippet.environment == "cityscapes"
    assert snippet.scene_name == "cityscapes_aachen_000000_000003"
    assert [f.index for f in snippet] == [0, 1, 2, 3, 4]
    assert DATASETS.get("cityscapes") is CityscapesSnippet
    assert DATASETS.get("cityscapes_sequences") is CityscapesSequences
    assert _tree(tmp_path) == before  # the user's folders are read, never written


def test_the_bonnet_cut_drops_bottom_rows_and_keeps_the_intrinsics(tmp_path: Path):
    write_snippet(tmp_path)
    snippet = _snippet(tmp_path, crop_bottom_fraction=0.25)
    frame = snippet[1]
    assert frame.image.shape == (3, 24, NATIVE_WIDTH)
    np.testing.assert_allclose(
        frame.image[2, :, 0].numpy(), native_image_bgr(1)[:24, 0, 0] / 255.0, atol=1e-6
    )
    np.testing.assert_allclose(frame.K.numpy(), [[FX, 0, U0], [0, FY, V0], [0, 0, 1]])


@pytest.mark.parametrize(
    "policy, size, expected",
    [
        # 64x24 after the cut, halved: f * 0.5, c -> (c + 0.5) * 0.5 - 0.5
        ("resize", (12, 32), [20.0, 20.5, 15.5, 7.25]),
        # 48x12 wants 4:1: a centred 64x16 window (rows 4..19) scaled by 0.75
        ("crop", (12, 48), [30.0, 30.75, 23.5, 8.125]),
    ],
)
def test_intrinsics_follow_the_cut_and_the_configured_size(tmp_path, policy, size, expected):
    write_snippet(tmp_path)
    snippet = _snippet(tmp_path, height=size[0], width=size[1], resize_policy=policy)
    frame = snippet[0]
    assert frame.image.shape == (3, *size)
    fx, fy, cx, cy = expected
    np.testing.assert_allclose(frame.K.numpy(), [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], rtol=1e-6)


def test_intrinsics_come_from_whichever_frame_has_a_camera_file(tmp_path: Path):
    write_snippet(tmp_path, frame_numbers=range(30))  # the camera file of the 20th frame only
    snippet = _snippet(tmp_path, crop_bottom_fraction=0.0)
    assert snippet.camera_path.name == "aachen_000000_000019_camera.json"
    assert len(snippet) == 30 and snippet.K[0, 0] == FX


def test_a_sequence_with_several_snippets_is_chosen_by_frame(tmp_path: Path):
    write_snippet(tmp_path, frame_numbers=range(0, 4))
    write_snippet(tmp_path, frame_numbers=range(20, 24), first_ns=FIRST_NS + 10**10)
    assert _snippet(tmp_path, frame=22).frame_numbers == [20, 21, 22, 23]
    assert _snippet(tmp_path, frame=0).frame_numbers == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="holds 2 snippets .frames 0-3, 20-23.; pass frame="):
        _snippet(tmp_path)
    with pytest.raises(DatasetFormatError, match="holds frame 10"):
        _snippet(tmp_path, frame=10)


def _write_collection(root: Path) -> None:
    """Four 6-frame snippets 100 s apart in train (bochum_000000 holds two), one in val."""
    write_snippet(root, "aachen", "000000", range(0, 6))
    write_snippet(root, "aachen", "000001", range(0, 6), first_ns=FIRST_NS + 10**11)
    write_snippet(root, "bochum", "000000", range(10, 16), first_ns=FIRST_NS + 2 * 10**11)
    write_snippet(root, "bochum", "000000", range(40, 46), first_ns=FIRST_NS + 3 * 10**11)
    write_snippet(root, "aachen", "000000", range(0, 6), split="val")


def test_a_collection_lists_every_snippet_of_the_split_in_order(tmp_path: Path):
    _write_collection(tmp_path)
    collection = CityscapesSequences(tmp_path, "train", height=12, width=32)
    assert [s.scene_name for s in collection.snippets] == [
        "cityscapes_aachen_000000_000000",
        "cityscapes_aachen_000001_000000",
        "cityscapes_bochum_000000_000010",
        "cityscapes_bochum_000000_000040",
    ]
    assert collection.environment == "cityscapes" and collection.cities == ["aachen", "bochum"]
    assert all(s.K.shape == (3, 3) and s[0].image.shape == (3, 12, 32) for s in collection.snippets)
    bochum = CityscapesSequences(tmp_path, "train", cities=["bochum"], environment="pre")
    assert [s.frame_numbers[0] for s in bochum.snippets] == [10, 40]
    assert {s.environment for s in bochum.snippets} == {"pre"}
    assert len(CityscapesSequences(tmp_path, "val").snippets) == 1


@pytest.mark.parametrize(
    "max_snippets, firsts",
    [(1, ["aachen_000000"]), (2, ["aachen_000000", "bochum_000000"]), (9, None)],
)
def test_max_snippets_spreads_evenly_and_deterministically(tmp_path, max_snippets, firsts):
    _write_collection(tmp_path)
    collection = CityscapesSequences(tmp_path, max_snippets=max_snippets)
    names = [f"{s.city}_{s.sequence}" for s in collection.snippets]
    assert names == (firsts or ["aachen_000000", "aachen_000001", "bochum_000000", "bochum_000000"])
    again = CityscapesSequences(tmp_path, max_snippets=max_snippets)
    assert [s.scene_name for s in again.snippets] == [s.scene_name for s in collection.snippets]
    with pytest.raises(ValueError, match="max_snippets must be at least 1"):
        CityscapesSequences(tmp_path, max_snippets=0)


@pytest.mark.parametrize("min_distance_m", [0.0, 0.5])
def test_triplets_never_span_two_snippets(tmp_path: Path, min_distance_m: float):
    _write_collection(tmp_path)
    snippets = CityscapesSequences(tmp_path, height=12, width=32).snippets
    triplets = SceneTriplets(snippets, min_distance_m=min_distance_m)
    if min_distance_m == 0:
        assert len(triplets) == 4 * 4  # four triplets in each 6-frame snippet
    fastest_mps = speed_mps(45)
    for i in range(len(triplets)):
        # snippets lie 100 s apart: a triplet across two would drive hundreds of metres
        distances_m = triplets[i].distances_m
        assert (distances_m > 0).all() and (distances_m < 3 * fastest_mps * DT_NS / 1e9).all()


def test_masks_from_boxes_follow_the_cut_and_the_resize(tmp_path: Path):
    stems = write_snippet(tmp_path)
    boxes = tmp_path / "boxes"
    boxes.mkdir()
    # native pixels: x in [0, 17), y in [0, 8) -> halved: columns 0..8 touched, rows 0..3
    (boxes / f"{stems[1]}_leftImg8bit.txt").write_text("0 0 17 8 car 0.9\n")
    # a box on the bonnet (rows 24..31) lies in the cut-off part
    (boxes / f"{stems[2]}_leftImg8bit.txt").write_text("10 26 30 31 car 0.8\n")
    # a box found on a half-size copy of the full frame
    (boxes / f"{stems[3]}_leftImg8bit.txt").write_text("# size 32 16\n16 4 24 8\n")
    snippet = _snippet(tmp_path, height=12, width=32, boxes_dir=boxes)
    expected = torch.ones(1, 12, 32)
    expected[:, 0:4, 0:9] = 0
    assert torch.equal(snippet[1].valid_mask, expected)
    assert torch.equal(snippet[2].valid_mask, torch.ones(1, 12, 32))
    assert torch.equal(snippet[0].valid_mask, torch.ones(1, 12, 32))  # no box file
    expected = torch.ones(1, 12, 32)
    expected[:, 4:8, 16:24] = 0  # native x 32..47, y 8..15, halved
    assert torch.equal(snippet[3].valid_mask, expected)
    triplet = SceneTriplets([snippet])[0]
    assert torch.equal(triplet.valid_mask[0], snippet[1].valid_mask)


def _remove(path: Path) -> None:
    path.unlink()


def _write(text: str):
    return lambda path: path.write_text(text)


def _edit_json(edit):
    def apply(path: Path) -> None:
        data = json.loads(path.read_text())
        edit(data)
        path.write_text(json.dumps(data))

    return apply


VEHICLE = "vehicle_sequence/train/aachen/aachen_000000_000002_vehicle.json"
TIMESTAMP = "timestamp_sequence/train/aachen/aachen_000000_000002_timestamp.txt"
CAMERA = "camera/train/aachen/aachen_000000_000004_camera.json"


@pytest.mark.parametrize(
    "relative_path, damage, message",
    [
        (VEHICLE, _remove, "not found"),
        (VEHICLE, _write('{"speed": 3.0,\n "yawRate": }'), "line 2: malformed JSON"),
        (VEHICLE, _write("[1, 2]"), "expected a JSON object"),
        (VEHICLE, _edit_json(lambda d: d.pop("speed")), "no 'speed' entry"),
        (VEHICLE, _edit_json(lambda d: d.update(speed="fast")), "'speed' must be a finite number"),
        (VEHICLE, _edit_json(lambda d: d.update(speed=-0.5)), "speed must not be negative"),
        (TIMESTAMP, _remove, "not found"),
        (TIMESTAMP, _write("12.5\n"), "line 1: expected one integer"),
        (TIMESTAMP, _write("--5\n"), "line 1: expected one integer"),
        (TIMESTAMP, _write(f"{FIRST_NS + DT_NS}\n"), "is not after the previous frame's"),
        (CAMERA, _write("{"), "malformed JSON"),
        (CAMERA, _edit_json(lambda d: d["intrinsic"].pop("u0")), "no 'intrinsic.u0' entry"),
        (CAMERA, _edit_json(lambda d: d["intrinsic"].update(fx=0)), "must be positive"),
    ],
)
def test_malformed_files_name_the_file(tmp_path, relative_path, damage, message):
    write_snippet(tmp_path)
    damage(tmp_path / relative_path)
    with pytest.raises(DatasetFormatError, match=message) as error:
        _snippet(tmp_path)
    assert str(tmp_path / relative_path) in str(error.value)


def test_a_snippet_without_a_camera_file_is_refused(tmp_path: Path):
    write_snippet(tmp_path)
    _remove(tmp_path / CAMERA)
    with pytest.raises(DatasetFormatError, match="no camera file for the snippet") as error:
        _snippet(tmp_path)
    assert str(tmp_path / "camera/train/aachen") in str(error.value)


@pytest.mark.parametrize(
    "arguments, message",
    [
        ({"city": "aachen", "split": "val"}, "leftImg8bit_sequence split folder .*val not found"),
        ({"city": "zurich", "split": "train"}, "city folder .*zurich not found; .* holds aachen"),
    ],
)
def test_missing_folders_are_named(tmp_path, arguments, message):
    write_snippet(tmp_path)
    with pytest.raises(DatasetFormatError, match=message):
        CityscapesSnippet(tmp_path, sequence="000000", **arguments)
    with pytest.raises(DatasetFormatError, match="leftImg8bit_sequence folder"):
        CityscapesSequences(tmp_path / "elsewhere")
    with pytest.raises(DatasetFormatError, match="no images aachen_000007_FRAME"):
        CityscapesSnippet(tmp_path, "train", "aachen", 7)


def test_a_missing_vehicle_or_timestamp_folder_is_named(tmp_path: Path):
    write_snippet(tmp_path)
    (tmp_path / "timestamp_sequence/train/aachen").rename(tmp_path / "moved")
    with pytest.raises(DatasetFormatError, match="timestamp_sequence city folder"):
        _snippet(tmp_path)
    (tmp_path / "vehicle_sequence").rename(tmp_path / "moved_vehicle")
    with pytest.raises(DatasetFormatError, match="Cityscapes vehicle_sequence folder"):
        _snippet(tmp_path)


def test_a_corrupt_image_raises_for_that_frame_only(tmp_path: Path):
    stems = write_snippet(tmp_path)
    image_dir = tmp_path / "leftImg8bit_sequence/train/aachen"
    (image_dir / f"{stems[2]}_leftImg8bit.png").write_bytes(b"\x89PNG broken")
    (image_dir / f"{stems[3]}_leftImg8bit.png").write_bytes(
        (image_dir / f"{stems[0]}_leftImg8bit.png").read_bytes()[:-40]  # truncated
    )
    snippet = _snippet(tmp_path)
    assert snippet[1].image.shape == (3, 24, NATIVE_WIDTH)
    with pytest.raises(CorruptImageError, match=f"{stems[2]}_leftImg8bit.png"):
        snippet[2]
    with pytest.raises(CorruptImageError, match=f"{stems[3]}_leftImg8bit.png"):
        snippet[3]


def test_an_image_of_another_size_is_a_corrupt_frame(tmp_path: Path):
    stems = write_snippet(tmp_path)
    path = tmp_path / f"leftImg8bit_sequence/train/aachen/{stems[4]}_leftImg8bit.png"
    cv2.imwrite(str(path), native_image_bgr(4)[:16])
    with pytest.raises(CorruptImageError, match="the scene's images are 64x32"):
        _snippet(tmp_path)[4]


def test_a_bad_crop_fraction_is_refused(tmp_path: Path):
    write_snippet(tmp_path)
    with pytest.raises(ValueError, match="crop_bottom_fraction must be in"):
        _snippet(tmp_path, crop_bottom_fraction=1.0)
