"""The units of a protocol fanned out over parallel jobs (`python train.py -m
experiment=<protocol> hydra/launcher=joblib`): one job per replicate r x strategy s, all writing
into the sweep's folder (`protocol.fanout`, deploy.protocol_options.FanoutOptions), then one
merge job that deploys nothing and writes protocol.json, the tables and the figures. The sweeper
that launches them is Hydra's plugin `hydra/sweeper: protocol_units`
(src/hydra_plugins/continual_slam_fanout), chosen by the protocol experiments.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig


def unit_overrides(config: DictConfig, folder: Path) -> list[list[str]]:
    """Each unit job's overrides: (replicate, strategy) for every replicate of the protocol
    and every strategy it deploys, all in `folder`."""
    from continual_slam.deploy.protocol import protocol_strategies, typed_protocol
    from continual_slam.evaluation.protocol.replicates import replicates

    typed = typed_protocol(config)
    return [
        [
            f"protocol.fanout.folder={folder}",
            f"protocol.fanout.replicate={replicate.index}",
            f"protocol.fanout.strategy={strategy}",
        ]
        for replicate in replicates(typed)
        for strategy in protocol_strategies(typed)
    ]


def merge_overrides(folder: Path) -> list[str]:
    """The merge job's overrides: after every unit, in `folder`."""
    return [f"protocol.fanout.folder={folder}", "protocol.fanout.merge=true"]
