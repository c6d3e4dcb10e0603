"""Every config composes, and registries and config groups agree in both directions."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys

import pytest
import yaml
from hydra.utils import get_class
from tests.testing.configs import CONF_DIR, compose_config, config_options

from continual_slam.config_groups import GROUP_DESCRIPTIONS
from continual_slam.registry import REGISTRIES

REGISTRY_GROUPS = {
    "datasets": "dataset",
    "strategies": "strategy",
    "buffers": "buffer",
    "slam": "slam",
}
#: the groups train.py chooses one option of (an add-on or environment is mounted with +...@...)
ALL_GROUPS = [name for name in GROUP_DESCRIPTIONS if name not in ("addon", "environment")]


@pytest.mark.parametrize("group", ALL_GROUPS)
def test_every_group_has_an_option(group):
    assert config_options(group), f"conf/{group}/ has no option"


@pytest.mark.parametrize(
    "group, option",
    [(g, o) for g in ALL_GROUPS for o in config_options(g)],
)
def test_every_option_composes_with_train(group, option):
    cfg = compose_config("train", [f"{group}={option}"])
    assert cfg.task == "adapt"


#: experiments that choose a deployment-only group (slam), which pretrain.yaml does not have:
#: the loop demos choose gtsam, the protocol's tables the odometry
DEPLOYMENT_ONLY_EXPERIMENTS = {
    "loop",
    "smoke_slam",
    "protocol",
    "protocol_48x160",
    "protocol_real",
    "protocol_smoke",
    "protocol_long",
    "catalogue",
    "update_cycles",
}


@pytest.mark.parametrize("group", ["dataset", "model", "loss", "trainer", "logger", "experiment"])
def test_pretrain_composes_with_every_option(group):
    for option in config_options(group):
        if group == "experiment" and option in DEPLOYMENT_ONLY_EXPERIMENTS:
            continue
        cfg = compose_config("pretrain", [f"{group}={option}"])
        assert cfg.task == "pretrain"


#: conf/strategy presets: a registered strategy combined with add-ons, under a name of its own
STRATEGY_PRESETS = {
    "ewc": "expert",
    "dual_ewc": "dual",
    "general_si": "general",
    "general_mas": "general",
    "general_agem": "general",
    "general_agem_unprojected": "general",
    "general_der": "general",
    "expert_distill": "expert",
}
#: conf/strategy aliases: the literature's name for a registered strategy, composing it unchanged
STRATEGY_ALIASES = {"replay": "general", "frozen": "fixed"}


@pytest.mark.parametrize("kind, group", sorted(REGISTRY_GROUPS.items()))
def test_registered_names_and_config_files_agree(kind, group):
    registry = REGISTRIES[kind]
    presets = {**STRATEGY_PRESETS, **STRATEGY_ALIASES} if group == "strategy" else {}
    assert set(registry.names()) | set(presets) == set(config_options(group)), (
        f"registered {kind} and the {group} options on Hydra's search path differ"
    )
    for name in [*registry.names(), *presets]:
        target = compose_config("train", [f"{group}={name}"])[group]["_target_"]
        expected = registry.get(presets.get(name, name))
        assert get_class(target) is expected, f"{group}={name} targets {target}"


def test_registered_addons_and_config_files_agree():
    registry = REGISTRIES["addons"]
    assert set(registry.names()) == set(config_options("addon"))
    for name in registry.names():
        override = f"+addon@strategy.addons.network.{name}={name}"
        cfg = compose_config("train", ["strategy=expert", override])
        target = cfg.strategy.addons.network[name]["_target_"]
        assert get_class(target) is registry.get(name), f"addon {name} targets {target}"


def test_train_py_prints_the_composed_job_config(repo_root, tmp_path):
    result = subprocess.run(
        [sys.executable, "train.py", "--cfg", "job"],
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "HYDRA_FULL_ERROR": "1"},
    )
    assert result.returncode == 0, result.stderr
    printed = yaml.safe_load(result.stdout)
    assert printed["task"] == "adapt"
    assert printed["loss"]["_target_"] == "continual_slam.losses.SelfSupervisedLoss"
    assert set(REGISTRY_GROUPS.values()) <= set(printed)


@pytest.mark.parametrize("preset", sorted(STRATEGY_PRESETS))
def test_a_strategy_preset_builds_its_strategy_with_its_addons(preset):
    from tests.testing.engine import PRESETS

    from continual_slam.deploy.adapt import build_strategy

    strategy = build_strategy(compose_config("train", [f"strategy={preset}"]))
    _, *attached = PRESETS[preset].split("+")
    expected = {}
    for spec in attached:
        learner, addon = spec.split(".")
        expected.setdefault(learner, []).append(addon)
    assert {k: list(v) for k, v in strategy.addons.items()} == expected
    if preset == "general_agem_unprojected":
        assert strategy.addons["network"]["agem"].project is False


#: groups whose options build this project's components from a `_target_`
COMPONENT_GROUPS = ("strategy", "slam", "addon", "loss", "model", "buffer")
#: restated values that differ from the class's default on purpose
CHOSEN_IN_CONFIG = {
    ("BalancedBuffer", "capacity"): "the config's budget; the class's None is unbounded",
    ("BalancedBuffer", "max_bytes"): "the config's budget; the class's None is unbounded",
    ("FifoBuffer", "capacity"): "the config's budget; the class's None is unbounded",
    ("FifoBuffer", "max_bytes"): "the config's budget; the class's None is unbounded",
}


def _restated_defaults(node, found: list) -> list:
    """(class, parameter, config value, code default) of every plain value a `_target_` node of
    this project restates where its class has a default."""
    if isinstance(node, dict):
        target = node.get("_target_")
        if isinstance(target, str) and target.startswith("continual_slam."):
            parameters = inspect.signature(get_class(target)).parameters
            for key, value in node.items():
                parameter = parameters.get(key)
                plain = not isinstance(value, dict) and "${" not in str(value)
                if plain and parameter is not None and parameter.default is not parameter.empty:
                    found.append((target.rsplit(".", 1)[1], key, value, parameter.default))
        for value in node.values():
            _restated_defaults(value, found)
    elif isinstance(node, list):
        for value in node:
            _restated_defaults(value, found)
    return found


@pytest.mark.parametrize("group", COMPONENT_GROUPS)
def test_a_component_config_restates_its_classs_defaults_unchanged(group):
    """A default lives in the code; a YAML names it (so it can be overridden by name) with the
    same value, unless CHOSEN_IN_CONFIG says why not."""
    differing = []
    for path in sorted((CONF_DIR / group).glob("*.yaml")):
        node = yaml.safe_load(path.read_text())
        for cls, key, value, default in _restated_defaults(node, []):
            same = list(value) == list(default) if isinstance(value, list) else value == default
            if not same and (cls, key) not in CHOSEN_IN_CONFIG:
                differing.append(
                    f"conf/{group}/{path.name}: {cls}.{key} {value!r}, code {default!r}"
                )
    assert not differing, "\n".join(differing)
