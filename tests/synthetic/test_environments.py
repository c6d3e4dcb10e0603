from dataclasses import replace

import pytest

from continual_slam.registry import UnknownNameError
from continual_slam.synthetic.environments import (
    EnvironmentSpec,
    get_environment,
    list_environments,
    resolve_environment,
)


def test_list_environments_names_the_required_ones_with_one_line_descriptions():
    listed = dict(list_environments())
    assert {"cityscapes_like", "kitti_like", "robotcar_like"} <= set(listed)
    assert len(listed) >= 4
    for name, description in listed.items():
        assert description and "\n" not in description
        assert get_environment(name).name == name


def test_environments_differ_in_camera_timing_layout_and_driving():
    envs = [get_environment(name) for name, _ in list_environments()]
    for field in (
        "native_size",
        "fps",
        "focal_x_ratio",
        "cruise_speed_mps",
        "block_length_m",
        "street_width_m",
        "building_height_m",
        "facade_colours",
        "sun_intensity",
    ):
        values = [getattr(env, field) for env in envs]
        assert len(set(values)) == len(values), f"two environments share {field}"


def test_unknown_environment_lists_valid_names():
    with pytest.raises(UnknownNameError) as error:
        get_environment("kitti_lke")
    message = str(error.value)
    assert "Did you mean 'kitti_like'" in message
    for name, _ in list_environments():
        assert name in message


def test_mapping_with_base_overrides_fields():
    env = resolve_environment(
        {
            "name": "foggy",
            "base": "kitti_like",
            "haze_distance_m": 40.0,
            "cruise_speed_mps": [2.0, 3.0],
        }
    )
    assert env.name == "foggy" and env.haze_distance_m == 40.0
    assert env.cruise_speed_mps == (2.0, 3.0)  # lists from YAML become tuples
    assert env.fps == get_environment("kitti_like").fps
    hash(env)  # specs are hashable (frozen, tuples only)


def test_mapping_errors_are_clear():
    with pytest.raises(ValueError, match="unknown environment field.*fsp.*valid fields"):
        resolve_environment({"name": "x", "base": "kitti_like", "fsp": 3})
    with pytest.raises(ValueError, match="needs a 'name'"):
        resolve_environment({"base": "kitti_like"})
    with pytest.raises(ValueError, match="has no 'base' and lacks field"):
        resolve_environment({"name": "x", "fps": 3.0})
    with pytest.raises(UnknownNameError):
        resolve_environment({"name": "x", "base": "nowhere"})


def test_full_mapping_without_base_round_trips():
    env = get_environment("robotcar_like")
    rebuilt = EnvironmentSpec.from_mapping({**env.to_dict(), "name": "copy"})
    assert replace(rebuilt, name=env.name) == env


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("fps", 0.0, "fps must be positive"),
        ("cruise_speed_mps", (9.0, 3.0), "cruise_speed_mps must be a range"),
        ("stop_probability", 1.5, "stop_probability must be a probability"),
        ("street_width_m", (5.0, 9.0), "narrower than 8 m"),
        ("facade_families", ("marble",), "facade_families must be taken from"),
        ("name", "a b", "name must be non-empty"),
    ],
)
def test_invalid_values_are_rejected(field, value, message):
    with pytest.raises(ValueError, match=message):
        replace(get_environment("kitti_like"), **{field: value})


def test_yaml_file_defines_an_environment(repo_root, tmp_path):
    example = get_environment(str(repo_root / "conf" / "environment" / "snowy_kitti.yaml"))
    assert example.name == "snowy_kitti" and example.lot_colour == (0.90, 0.92, 0.95)
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\nbase: kitti_like\nfps: -1\n")
    with pytest.raises(ValueError, match="broken.yaml.*fps must be positive"):
        get_environment(str(broken))
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        get_environment(str(tmp_path / "missing.yaml"))
