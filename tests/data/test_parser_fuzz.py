"""Property tests of the loaders' file parsers: arbitrary text never crashes them, a malformed
file gives a DatasetFormatError naming it, and well-formed files give back what was written."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from continual_slam.data import cityscapes, folder, kitti_raw, robotcar
from continual_slam.data.files import DatasetFormatError, read_number_rows
from continual_slam.data.kitti_odometry import read_calibration

SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

#: text that looks like data files: numbers, separators, words, NaN, blank lines
TOKENS = st.sampled_from(
    [
        "0",
        "1",
        "-2.5",
        "1e3",
        "nan",
        "inf",
        "abc",
        ",",
        " ",
        "\t",
        "\n",
        ":",
        "P0:",
        "P2:",
        "#",
        "{",
        "}",
        '"speed"',
        "fx",
        "=",
        "1,2",
        "\r\n",
        "",
        "9" * 400,
    ]
)
MESSY_TEXT = st.one_of(st.text(max_size=300), st.lists(TOKENS, max_size=80).map("".join))


# every example's file in its own folder under one per process, removed when the process exits
# (a folder per example in /tmp, never removed, had reached 62,000 of them)
_EXAMPLES = tempfile.TemporaryDirectory(prefix="cslam-fuzz-")


def _write(text: str, name: str) -> Path:
    folder_path = Path(tempfile.mkdtemp(dir=_EXAMPLES.name))
    path = folder_path / name
    path.write_text(text)
    return path


PARSERS = {
    "times.txt": lambda p: read_number_rows(p, 1),
    "poses.txt": lambda p: read_number_rows(p, 12),
    "calib.txt": read_calibration,
    "oxts.txt": kitti_raw.read_oxts_speed_mps,
    "stereo.timestamps": robotcar.read_stereo_timestamps,
    "ins.csv": lambda p: robotcar.read_csv_columns(p, ("timestamp", "velocity_north")),
    "stereo.txt": robotcar.read_extrinsics,
    "stereo_narrow_left.txt": robotcar.read_camera_model,
    "vehicle.json": cityscapes.read_speed_mps,
    "timestamp.txt": cityscapes.read_timestamp_ns,
    "camera.json": cityscapes.read_intrinsics,
    "intrinsics.yaml": folder.read_intrinsics,
    "speed.csv": folder.read_speed_csv,
}


@pytest.mark.parametrize("name", sorted(PARSERS))
@SETTINGS
@given(text=MESSY_TEXT)
def test_arbitrary_text_gives_a_value_or_an_error_naming_the_file(name, text):
    path = _write(text, name)
    try:
        PARSERS[name](path)
    except DatasetFormatError as error:
        assert str(path) in str(error)


finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@SETTINGS
@given(rows=st.lists(st.lists(finite, min_size=12, max_size=12), min_size=1, max_size=20))
def test_well_formed_tables_read_back_exactly(rows):
    text = "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in rows)
    np.testing.assert_array_equal(read_number_rows(_write(text, "poses.txt"), 12), np.array(rows))


@SETTINGS
@given(values=st.lists(finite, min_size=12, max_size=12), key=st.sampled_from(["P0", "P2"]))
def test_calibration_rows_read_back_exactly(values, key):
    text = "P1: " + " ".join(["0"] * 12) + f"\n{key}: " + " ".join(map(repr, values)) + "\n"
    matrices = read_calibration(_write(text, "calib.txt"))
    np.testing.assert_array_equal(matrices[key], np.reshape(values, (3, 4)))


@SETTINGS
@given(
    rows=st.lists(
        st.tuples(st.floats(0, 1e4, allow_nan=False), st.floats(0, 100, allow_nan=False)),
        min_size=2,
        max_size=20,
        unique_by=lambda row: row[0],
    ),
    header=st.booleans(),
)
def test_speed_csv_reads_back_sorted_rows_exactly(rows, header):
    rows = sorted(rows)
    text = ("timestamp_s,speed_mps\n" if header else "") + "".join(
        f"{t!r},{v!r}\n" for t, v in rows
    )
    times_s, speeds_mps = folder.read_speed_csv(_write(text, "speed.csv"))
    np.testing.assert_array_equal(times_s, [t for t, _ in rows])
    np.testing.assert_array_equal(speeds_mps, [v for _, v in rows])


@SETTINGS
@given(speed_mps=st.floats(0, 100, allow_nan=False), extra=st.dictionaries(st.text(), st.text()))
def test_cityscapes_vehicle_speed_reads_back_exactly(speed_mps, extra):
    text = json.dumps({**extra, "speed": speed_mps})
    assert cityscapes.read_speed_mps(_write(text, "vehicle.json")) == speed_mps
