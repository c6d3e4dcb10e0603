"""The typed config nodes: their schemas registered with Hydra, and read back as objects.

`register_configs()` stores `AdaptationOptions` (`continual_slam.adaptation.options`, where each
default is defined) in Hydra's ConfigStore as `adaptation/base`; conf/train.yaml composes it, so
every option is settable from the command line (`python train.py adaptation.update_cycles=3`)
and a wrong type fails there, naming the key. `hydra_plugins.continual_slam_configs` calls it when
Hydra scans its plugins, so every composition (train.py, the compose API) finds the schema.
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.errors import ConfigError


def register_configs() -> None:
    """Put the structured config schemas into Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(group="adaptation", name="base", node=AdaptationOptions)


def adaptation_options(cfg: DictConfig) -> AdaptationOptions:
    """`cfg.adaptation` as AdaptationOptions, type-checked and validated (missing keys take
    the defaults); errors name the key under `adaptation.`."""
    values = OmegaConf.to_container(cfg.adaptation, resolve=True)
    try:
        typed = OmegaConf.merge(OmegaConf.structured(AdaptationOptions), values)
        return OmegaConf.to_object(typed)
    except OmegaConfBaseException as error:
        key = getattr(error, "full_key", None)
        raise ConfigError(f"adaptation.{key}: {error.msg}" if key else str(error)) from None
    except ValueError as error:  # AdaptationOptions' own checks, whose messages name the key
        raise ConfigError(str(error)) from None
