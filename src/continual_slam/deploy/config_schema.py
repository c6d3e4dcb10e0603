"""The typed config nodes: their schemas registered with Hydra, and read back as objects.

`register_configs()` stores `AdaptationOptions` (`continual_slam.adaptation.options`),
`PretrainingOptions` (`continual_slam.deploy.pretraining_options`) and `ProtocolOptions`
(`continual_slam.deploy.protocol_options`), where each default is defined, in Hydra's
ConfigStore as `adaptation/base`, `pretraining/base` and `protocol/base`. conf/train.yaml
composes the first two, the protocol experiments the third, so every option is settable from
the command line (`python train.py adaptation.update_cycles=3 pretraining.steps=600`) and a
wrong type or an unknown key fails there, naming the key.
`hydra_plugins.continual_slam_configs` calls it when Hydra scans its plugins, so every
composition (train.py, the compose API) finds the schemas.
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.deploy.pretraining_options import PretrainingOptions
from continual_slam.deploy.protocol_options import ProtocolOptions
from continual_slam.errors import ConfigError


def register_configs() -> None:
    """Put the structured config schemas into Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    store.store(group="adaptation", name="base", node=AdaptationOptions)
    store.store(group="pretraining", name="base", node=PretrainingOptions)
    store.store(group="protocol", name="base", node=ProtocolOptions)


def adaptation_options(cfg: DictConfig) -> AdaptationOptions:
    """`cfg.adaptation` as AdaptationOptions, type-checked and validated (missing keys take
    the defaults); errors name the key under `adaptation.`."""
    return _typed(cfg.adaptation, AdaptationOptions, "adaptation")


def pretraining_options(cfg: DictConfig) -> PretrainingOptions:
    """`cfg.pretraining` as PretrainingOptions (missing keys take the defaults, `seed` and
    `min_distance_m` resolved against `cfg`); errors name the key under `pretraining.`."""
    return _typed(cfg.pretraining, PretrainingOptions, "pretraining")


def protocol_options(cfg: DictConfig) -> ProtocolOptions:
    """`cfg.protocol` as ProtocolOptions (missing optional keys take the defaults, a missing
    defining key fails); errors name the key under `protocol.`."""
    return _typed(cfg.protocol, ProtocolOptions, "protocol")


def _typed(node: DictConfig, schema: type, prefix: str):
    values = OmegaConf.to_container(node, resolve=True)
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), values))
    except OmegaConfBaseException as error:
        key = getattr(error, "full_key", None)
        raise ConfigError(f"{prefix}.{key}: {error.msg}" if key else str(error)) from None
    except ValueError as error:  # the schema's own checks, whose messages name the key
        raise ConfigError(str(error)) from None
