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
    """The protocol of `cfg.protocol` over every strategy it names, in the job's folder or, in
    a fan-out's job, in the folder its jobs share (protocol.fanout.folder); returns
    protocol.json (a unit: its replicate's folder)."""
    from continual_slam.deploy.protocol import protocol_strategies, run_protocol, typed_protocol

    typed = typed_protocol(cfg)
    folder = typed.protocol.fanout.folder
    names = protocol_strategies(typed)
    task = [o for o in HydraConfig.get().overrides.task if not o.startswith("protocol.fanout.")]
    command = " ".join(["python train.py", *task])
    return run_protocol(
        cfg,
        Path(folder) if folder else output_dir,
        compose_strategy_configs(names),
        command=command,
    )
