"""`python train.py experiment=protocol`: the protocol runner inside the Hydra job."""

from __future__ import annotations

from pathlib import Path

from hydra import compose
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


def compose_strategy_configs(names: list[str]) -> dict[str, DictConfig]:
    """Each strategy's config node as `python train.py <this job's overrides> strategy=NAME`
    composes it, so the experiment's settings apply to every strategy."""
    hydra_cfg = HydraConfig.get()
    overrides = [
        o for o in hydra_cfg.overrides.task if o.split("=", 1)[0].lstrip("+~") != "strategy"
    ]
    return {
        name: compose(
            config_name=hydra_cfg.job.config_name, overrides=[*overrides, f"strategy={name}"]
        ).strategy
        for name in names
    }


def run_protocol_job(cfg: DictConfig, output_dir: Path) -> Path:
    """The protocol of `cfg.protocol` over every strategy it names; returns protocol.json."""
    from continual_slam.deploy.protocol import run_protocol

    protocol = cfg.protocol
    names = [str(name) for name in protocol.strategies]
    ablates = protocol.ablation.update_cycles or protocol.ablation.get("adaptive_thresholds")
    if ablates and str(protocol.ablation.strategy) not in names:
        names.append(str(protocol.ablation.strategy))
    command = " ".join(["python train.py", *HydraConfig.get().overrides.task])
    return run_protocol(cfg, output_dir, compose_strategy_configs(names), command=command)
