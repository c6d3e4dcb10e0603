"""The installed plugin is found through its entry point and its Hydra search path plugin."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import pytest
import yaml
from continual_slam.registry import STRATEGIES
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import get_class, instantiate

from continual_slam_lwf import LwfStrategy

# The main repository's conf/, beside plugins/ (the plugin adds to it, it has no train.yaml).
MAIN_CONF_DIR = Path(__file__).resolve().parents[3] / "conf"


@pytest.fixture
def main_conf():
    if not (MAIN_CONF_DIR / "train.yaml").is_file():
        pytest.skip(f"continual_slam's conf/ not found at {MAIN_CONF_DIR}")
    with initialize_config_dir(config_dir=str(MAIN_CONF_DIR), version_base="1.3"):
        yield


def test_entry_point_registers_the_plugin_class():
    assert "lwf" in STRATEGIES.names()
    assert STRATEGIES.get("lwf") is LwfStrategy


def test_shipped_yaml_targets_the_registered_class():
    shipped = files("continual_slam_lwf.conf") / "strategy" / "lwf.yaml"
    config = yaml.safe_load(shipped.read_text())
    assert get_class(config["_target_"]) is STRATEGIES.get("lwf")
    assert config["_partial_"] is True


def test_strategy_lwf_is_a_group_option_and_composes_with_train(main_conf):
    options = GlobalHydra.instance().config_loader().get_group_options("strategy")
    assert {"lwf", "dual", "expert"} <= set(options)
    cfg = compose(config_name="train", overrides=["strategy=lwf"])
    assert cfg.task == "adapt"
    assert cfg.strategy._target_ == "continual_slam_lwf.strategy.LwfStrategy"
    factory = instantiate(cfg.strategy)
    assert factory.func is LwfStrategy
    assert factory.keywords["distillation_weight"] == cfg.strategy.distillation_weight
