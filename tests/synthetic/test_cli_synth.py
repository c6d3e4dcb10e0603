import argparse

import numpy as np
import pytest

from continual_slam.cli.synth import add_synth_parser


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cslam")
    add_synth_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


def test_synth_writes_scene_k_and_reuses_it(tmp_path, capsys):
    argv = [
        "synth",
        "--env",
        "downtown_like",
        "--scene",
        "3",
        "--frames",
        "5",
        "--height",
        "16",
        "--width",
        "40",
        "--out",
        str(tmp_path),
    ]
    assert run(argv) == 0
    assert "wrote downtown_like_03 (5 frames, 16x40)" in capsys.readouterr().out
    sequence = tmp_path / "sequences" / "03"
    assert len(list((sequence / "image_2").glob("*.png"))) == 5
    assert len(list((sequence / "depth").glob("*.npy"))) == 5
    for name in ("calib.txt", "times.txt", "speed.txt"):
        assert (sequence / name).is_file()
    assert np.loadtxt(tmp_path / "poses" / "03.txt").shape == (5, 12)
    assert run(argv) == 0
    assert "reused" in capsys.readouterr().out


def test_native_size_is_the_default(tmp_path):
    assert (
        run(
            [
                "synth",
                "--env",
                "robotcar_like",
                "--scene",
                "0",
                "--frames",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    calib = (tmp_path / "sequences" / "00" / "calib.txt").read_text().split()
    assert float(calib[3]) == pytest.approx(0.503 * 160)  # cx of the 160x120 camera


def test_unknown_environment_lists_the_valid_ones(tmp_path, capsys):
    assert (
        run(["synth", "--env", "mars", "--scene", "0", "--frames", "3", "--out", str(tmp_path)])
        == 2
    )
    error = capsys.readouterr().err
    assert "unknown environment 'mars'" in error and "kitti_like" in error
    assert not (tmp_path / "sequences").exists()


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--frames", "0"), ("--frames", "-3"), ("--scene", "100"), ("--height", "x")],
)
def test_bad_numbers_are_rejected_by_the_parser(tmp_path, capsys, flag, value):
    options = {"--env": "kitti_like", "--scene": "0", "--frames": "3", "--out": str(tmp_path)}
    options[flag] = value
    with pytest.raises(SystemExit) as exit_info:
        run(["synth", *(word for pair in options.items() for word in pair)])
    assert exit_info.value.code == 2
    assert f"argument {flag}" in capsys.readouterr().err


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert (
        run(
            [
                "synth",
                "--env",
                "kitti_like",
                "--scene",
                "0",
                "--frames",
                "2",
                "--out",
                str(blocker / "out"),
            ]
        )
        == 2
    )
    assert "cannot write into output folder" in capsys.readouterr().err
