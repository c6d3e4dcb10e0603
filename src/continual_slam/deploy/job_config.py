"""train.py's config composed outside a train.py process (the live session, `cslam live`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from continual_slam.deploy.preflight import resolve_every_value
from continual_slam.errors import MissingFileError

#: this checkout's conf/ (train.yaml's folder)
DEFAULT_CONFIG_DIR = Path(__file__).resolve().parents[3] / "conf"


def compose_job_config(
    overrides: Sequence[str], output_dir: Path, config_dir: Path | None = None
) -> tuple[DictConfig, dict[str, str]]:
    """The config `python train.py <overrides>` would run in `output_dir`, every value
    resolved (`${hydra:runtime.output_dir}` is `output_dir`, as in a job), and the config
    groups' chosen options. A missing or unresolvable value is a ConfigError naming its key."""
    config_dir = Path(config_dir or DEFAULT_CONFIG_DIR)
    if not (config_dir / "train.yaml").is_file():
        raise MissingFileError(f"no train.yaml in {config_dir}: pass config_dir")
    with initialize_config_dir(config_dir=str(config_dir.resolve()), version_base="1.3"):
        cfg = compose("train", overrides=list(overrides), return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(Path(output_dir).absolute())
    choices = {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items() if v is not None}
    hydra_config = HydraConfig.instance()
    previous = hydra_config.cfg
    hydra_config.set_config(cfg)
    try:
        with open_dict(cfg):
            del cfg["hydra"]
        return resolve_every_value(cfg, choices), choices
    finally:
        hydra_config.cfg = previous
