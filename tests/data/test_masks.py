from pathlib import Path

import pytest
import torch

from continual_slam.data.masks import box_file_to_valid_mask, read_box_file


def test_boxes_zero_the_mask_inside_and_keep_it_outside(tmp_path: Path):
    path = tmp_path / "000001.txt"
    path.write_text("# boxes from a detector\n2 1 5 3 car 0.9\n\n")
    mask = box_file_to_valid_mask(path, height=6, width=8)
    expected = torch.ones(1, 6, 8)
    expected[:, 1:3, 2:5] = 0  # x in [2, 5), y in [1, 3) for a box with integer corners
    assert torch.equal(mask, expected)


def test_boxes_are_rescaled_with_the_image(tmp_path: Path):
    path = tmp_path / "b.txt"
    path.write_text("# size 16 12\n4 2 10 6\n")
    mask = box_file_to_valid_mask(path, height=6, width=8)
    expected = torch.ones(1, 6, 8)
    expected[:, 1:3, 2:5] = 0
    assert torch.equal(mask, expected)


def test_missing_box_file_means_no_dynamic_objects(tmp_path: Path):
    assert torch.equal(box_file_to_valid_mask(tmp_path / "none.txt", 4, 5), torch.ones(1, 4, 5))


@pytest.mark.parametrize(
    "content, message",
    [
        ("1 2 3\n", "expected"),
        ("1 2 x 4\n", "numbers"),
        ("5 2 1 4\n", "min <= max"),
        ("nan 0 1 1\n", "finite"),
        ("# size 0 4\n", "positive"),
    ],
)
def test_malformed_box_file_names_file_and_line(tmp_path: Path, content: str, message: str):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(ValueError, match=message) as error:
        read_box_file(path)
    assert f"{path}:1" in str(error.value)
