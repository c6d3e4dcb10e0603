"""train.py's config composed outside a train.py process (the live session, `cslam live`,
and tests), with Hydra's runtime node set as in a job."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from continual_slam.errors import MissingFileError

#: this checkout's conf/ (train.yaml's folder)
DEFAULT_CONFIG_DIR = Path(__file__).resolve().parents[3] / "conf"


@contextmanager
def job_config(
    overrides: Sequence[str],
    output_dir: Path,
    config_dir: Path | None = None,
    config_name: str = "train",
) -> Iterator[tuple[DictConfig, dict[str, str]]]:
    """The config `python train.py --config-name <config_name> <overrides>` would run in
    `output_dir`, unresolved, and the config groups' chosen options; while the block runs,
    Hydra's runtime node is set as in a job (`${hydra:runtime.output_dir}` is `output_dir`)."""
    config_dir = Path(config_dir or DEFAULT_CONFIG_DIR)
    if not (config_dir / f"{config_name}.yaml").is_file():
        raise MissingFileError(f"no {config_name}.yaml in {config_dir}: pass config_dir")
    with initialize_config_dir(config_dir=str(config_dir.resolve()), version_base="1.3"):
        cfg = compose(config_name, overrides=list(overrides), return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(Path(output_dir).absolute())
    choices = {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items() if v is not None}
    hydra_config = HydraConfig.instance()
    previous = hydra_config.cfg
    hydra_config.set_config(cfg)
    try:
        with open_dict(cfg):
            del cfg["hydra"]
        yield cfg, choices
    finally:
        hydra_config.cfg = previous
