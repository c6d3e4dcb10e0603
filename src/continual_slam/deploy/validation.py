"""Config checks that run before any work starts, with messages that say what to change."""

from __future__ import annotations

from hydra.utils import get_class
from omegaconf import DictConfig

from continual_slam.deploy.config_schema import adaptation_options, pretraining_options
from continual_slam.errors import ConfigError
from continual_slam.registry import REGISTRIES
from continual_slam.slam.loop_verification import THRESHOLDS


def _check_registered(node, group: str, kind: str, singular: str) -> None:
    """`node._target_` must be a class registered under `kind`; `group` names the node."""
    if node is None or "_target_" not in node:
        return
    registry = REGISTRIES[kind]
    target = str(node._target_)
    try:
        cls = get_class(target)
    except Exception as error:
        raise ConfigError(
            f"{group}._target_ {target!r} cannot be imported ({error}); "
            f"registered {kind}: {', '.join(registry.names())}"
        ) from None
    if cls not in dict(registry.items()).values():
        raise ConfigError(
            f"{group}._target_ {target!r} is not a registered {singular}; "
            f"registered: {', '.join(registry.names())}"
        )


def _check_verifier(slam) -> None:
    """slam.verifier (gtsam backend): a known threshold kind and a positive value for it."""
    verifier = None if slam is None else slam.get("verifier")
    if verifier is None:
        return
    threshold = str(verifier.get("threshold", "relative"))
    if threshold not in THRESHOLDS:
        raise ConfigError(
            f"slam.verifier.threshold must be 'relative' (max_error_ratio times the scene's "
            f"odometry-step photometric error) or 'absolute' (max_photometric_error), got "
            f"{threshold!r}"
        )
    key = "max_error_ratio" if threshold == "relative" else "max_photometric_error"
    if verifier.get(key) is None or not float(verifier.get(key)) > 0:
        raise ConfigError(
            f"slam.verifier.{key} must be positive for threshold={threshold}, got "
            f"{verifier.get(key)}"
        )
    if threshold == "relative" and int(verifier.get("reference_window", 1)) < 1:
        raise ConfigError(
            "slam.verifier.reference_window (odometry steps in the running median) must be at "
            f"least 1, got {verifier.reference_window}"
        )


def validate_adaptation_config(cfg: DictConfig) -> None:
    """Refuse impossible values and unknown components before the run builds anything."""
    options = adaptation_options(cfg)  # the types and AdaptationOptions' own checks
    trainer = cfg.get("trainer") or {}
    distributed = {
        key: trainer.get(key)
        for key, single in (("strategy", "auto"), ("devices", 1), ("num_nodes", 1))
        if trainer.get(key, single) != single
    }
    if distributed:
        raise ConfigError(
            f"trainer {distributed}: the deployment job adapts one stream in one process; "
            "distributed training is for pre-training (--config-name pretrain), and sweeps run "
            "in parallel through a Hydra launcher (docs/scaling.md)"
        )
    scales = options.loss_scales
    num_scales = int(cfg.loss.num_scales)
    if scales is not None and not set(scales) <= set(range(num_scales)):
        raise ConfigError(
            f"adaptation.loss_scales must list distinct scales of 0..{num_scales - 1} "
            f"(loss.num_scales = {num_scales}), or be null; got {list(scales)}"
        )
    if not cfg.stream.get("scenes"):
        raise ConfigError("stream.scenes is empty: a deployment needs at least one scene")
    if cfg.get("pretraining") is not None:
        pretraining_options(cfg)  # its own checks (PretrainingOptions), naming the key
    _check_registered(cfg.get("strategy"), "strategy", "strategies", "strategy")
    _check_registered(cfg.get("buffer"), "buffer", "buffers", "replay buffer")
    _check_registered(cfg.get("slam"), "slam", "slam", "SLAM backend")
    _check_verifier(cfg.get("slam"))
    for key in ("pretraining_scenes", "scenes"):
        for position, scene in enumerate(cfg.stream.get(key) or []):
            _check_registered(scene, f"stream.{key}[{position}]", "datasets", "dataset")
    buffer = cfg.get("buffer")
    strategy_cls = get_class(str(cfg.strategy._target_))
    if getattr(strategy_cls, "uses_replay", False) and buffer is not None:
        if buffer.get("capacity") is not None and int(buffer.capacity) < 1:
            raise ConfigError(
                f"buffer.capacity is {buffer.capacity}, but strategy {cfg.strategy._target_} "
                "replays samples: give a capacity of at least 1 (or null for no limit)"
            )
