"""The config groups of a `conf/` folder (a folder per group, a YAML file per option), for the
generated table in the README and docs/getting-started.md (`cslam results render`, block
`results:config:groups`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

#: what each group of conf/ chooses; a group without a line here is an error when rendering
GROUP_DESCRIPTIONS = {
    "dataset": "the scene class and its arguments, read by `stream=single`",
    "stream": "the pre-training scenes and the scenes to deploy on",
    "model": "depth and pose networks, initial weights",
    "loss": "the self-supervised objective",
    "strategy": "the continual-learning strategy; the presets add add-ons to one "
    "(`cslam list strategies` says what each composes)",
    "addon": "a method added to one learner of the strategy: "
    "`+addon@strategy.addons.<learner>.<name>=<name>`",
    "buffer": "the replay buffer policy and its budgets",
    "slam": "the SLAM backend",
    "trainer": "the Lightning Trainer",
    "logger": "experiment loggers",
    "adaptation": "the online updates' options; `base` is the typed schema "
    "(continual_slam.adaptation.options.AdaptationOptions), a file a preset over it",
    "pretraining": "the stream's pre-training options; `base` is the typed schema "
    "(continual_slam.deploy.pretraining_options.PretrainingOptions)",
    "environment": "synthetic environments of your own: `+environment@dataset.environment=<name>`",
    "experiment": "bundles of overrides (`conf/experiment/<name>.yaml` says what each is for)",
}


@dataclass(frozen=True)
class ConfigGroup:
    """One folder of conf/: its options (file names without .yaml) and train.yaml's default."""

    name: str
    description: str
    options: list[str]
    default: str | None


def config_groups(conf_dir: Path) -> list[ConfigGroup]:
    """Every group of `conf_dir`, in the order of train.yaml's defaults list, then the rest by
    name; KeyError for a group GROUP_DESCRIPTIONS does not describe."""
    defaults = _train_defaults(conf_dir / "train.yaml")
    folders = sorted(path.name for path in conf_dir.iterdir() if path.is_dir())
    ordered = [name for name in defaults if name in folders or defaults[name]] + [
        name for name in folders if name not in defaults
    ]
    groups = []
    for name in ordered:
        if name not in GROUP_DESCRIPTIONS:
            raise KeyError(f"conf/{name}/ has no description in config_groups.GROUP_DESCRIPTIONS")
        options = sorted(path.stem for path in (conf_dir / name).glob("*.yaml"))
        default = defaults.get(name)
        if default is not None and default not in options:
            options.insert(0, default)  # a schema in Hydra's ConfigStore, not a file
        groups.append(ConfigGroup(name, GROUP_DESCRIPTIONS[name], options, default))
    return groups


def _train_defaults(train_yaml: Path) -> dict[str, str | None]:
    """{group: option} of train.yaml's defaults list (`_self_` left out)."""
    entries = yaml.safe_load(train_yaml.read_text()).get("defaults", [])
    chosen: dict[str, str | None] = {}
    for entry in entries:
        if isinstance(entry, dict):
            for group, option in entry.items():
                chosen[str(group).split("@")[0].removeprefix("override ")] = option
    return chosen
