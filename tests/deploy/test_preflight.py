"""The checks before any work: every shipped config passes, each mistake is refused by name."""

from __future__ import annotations

import contextlib

import pytest
import torch
from omegaconf import OmegaConf, open_dict
from tests.testing.configs import config_options, hydra_job_config

from continual_slam.deploy.preflight import (
    PRETRAIN_KEYS,
    TRAIN_KEYS,
    check_before_work,
    check_target_options,
    target_nodes,
)
from continual_slam.errors import ConfigError, InputFileError, MissingFileError


def _lenient(cfg):
    """`cfg` resolved, a missing value (a dataset's root) as a string (tested on its own)."""

    def filled(value):
        if isinstance(value, dict):
            return {key: filled(child) for key, child in value.items()}
        if isinstance(value, list):
            return [filled(child) for child in value]
        return "missing" if value == "???" else value

    return OmegaConf.create(filled(OmegaConf.to_container(cfg, resolve=True)))


def _group_compositions():
    for group in ("strategy", "buffer", "slam", "logger", "trainer", "dataset", "adaptation"):
        for option in config_options(group):
            yield [f"{group}={option}", *(["stream=single"] if group == "dataset" else [])]
    for experiment in config_options("experiment"):
        roots = [f"data_roots.{name}=/data" for name in ("kitti", "robotcar", "cityscapes")]
        yield [f"experiment={experiment}", *(roots if experiment == "protocol_real" else [])]


@pytest.fixture
def compose_config(tmp_path):
    """compose_config(name, overrides): the job's config, Hydra's node set for the test."""
    with contextlib.ExitStack() as stack:
        yield lambda name, overrides=(): stack.enter_context(
            hydra_job_config(name, list(overrides), tmp_path / "run")
        )


@pytest.mark.parametrize("overrides", list(_group_compositions()), ids=" ".join)
def test_every_shipped_composition_has_only_known_keys_and_options(compose_config, overrides):
    cfg = compose_config("train", overrides)
    assert set(cfg.keys()) <= TRAIN_KEYS
    for path, node in target_nodes(_lenient(cfg)):
        check_target_options(node, path)


def test_the_default_job_and_the_pretraining_job_pass_whole(compose_config):
    check_before_work(compose_config("train"))
    pretrain = compose_config("pretrain", ["experiment=smoke"])
    assert set(pretrain.keys()) <= PRETRAIN_KEYS
    check_before_work(pretrain)


def test_an_unknown_top_level_key_is_refused_with_where_that_setting_is(compose_config):
    cfg = compose_config("train", ["+update_cycles=3"])
    with pytest.raises(
        ConfigError, match=r"update_cycles is not a setting.*adaptation\.update_cycles=3"
    ):
        check_before_work(cfg, overrides=["+update_cycles=3"])


def test_a_dataset_the_stream_does_not_read_is_refused_and_stream_single_is_named(compose_config):
    cfg = compose_config("train", ["dataset=kitti"])
    with pytest.raises(ConfigError, match="dataset=kitti is not used.*stream=single"):
        check_before_work(cfg, overrides=["dataset=kitti"])
    cfg = compose_config("train", ["dataset=toy"])
    with pytest.raises(ConfigError, match=r"dataset.num_frames=5 is not used"):
        check_before_work(cfg, overrides=["dataset.num_frames=5"])


def test_a_missing_value_names_its_key_and_the_file_describing_it(compose_config, tmp_path):
    overrides = ["dataset=kitti", "stream=single"]
    cfg = compose_config("train", overrides)
    with pytest.raises(ConfigError, match=r"dataset.root must be given.*conf/dataset/kitti.yaml"):
        check_before_work(cfg, overrides=overrides, choices={"dataset": "kitti"})
    cfg = compose_config("train", [*overrides, f"dataset.root={tmp_path / 'nowhere'}"])
    with pytest.raises(MissingFileError, match="dataset.root: .*nowhere does not exist"):
        check_before_work(cfg, overrides=overrides)


def test_a_value_of_the_wrong_type_names_the_key_and_the_type(compose_config):
    cfg = compose_config("train", ["buffer.capacity=abc"])
    with pytest.raises(ConfigError, match=r"buffer.capacity must be an integer or null, got 'abc'"):
        check_before_work(cfg)
    cfg = compose_config("train", ["buffer=reservoir", "buffer.capacity=2.5"])
    with pytest.raises(ConfigError, match=r"buffer.capacity must be an integer or null, got 2.5"):
        check_before_work(cfg)  # a subclass's (*args, **kwargs) is checked against its base


def test_an_option_a_component_does_not_take_is_refused_with_the_nearest_one(compose_config):
    cfg = compose_config("train", ["+buffer.capacty=3"])
    with pytest.raises(ConfigError, match=r"buffer.capacty is not an option.*buffer.capacity\?"):
        check_before_work(cfg)


def test_a_literal_option_names_its_choices(compose_config):
    cfg = compose_config("train", ["+addon@strategy.addons.generalizer.ewc=ewc"])
    with open_dict(cfg):
        cfg.strategy.addons.generalizer.ewc.mode = "seperate"
    with pytest.raises(ConfigError, match=r"strategy.addons.generalizer.ewc.mode must be one of"):
        check_before_work(cfg)


def test_a_weights_file_that_is_not_one_is_refused_in_one_line(compose_config, tmp_path):
    garbage = tmp_path / "weights.pt"
    garbage.write_bytes(bytes(range(256)) * 8)
    cfg = compose_config("train", [f"model.weights.path={garbage}"])
    with pytest.raises(InputFileError) as refused:
        check_before_work(cfg)
    message = str(refused.value)
    assert str(garbage) in message and "\n" not in message and "file an issue" not in message
    torch.save({"something": 1}, garbage)  # a torch file, not this project's weights
    with pytest.raises(InputFileError, match="not a continual_slam.weights file"):
        check_before_work(cfg)


def test_init_state_must_be_a_folder(compose_config, tmp_path):
    cfg = compose_config("train", [f"init_state={tmp_path / 'state'}"])
    with pytest.raises(MissingFileError, match="init_state: .* is not a folder"):
        check_before_work(cfg)
