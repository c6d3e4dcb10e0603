"""`hydra/sweeper: protocol_units`: `python train.py -m experiment=<protocol>
hydra/launcher=joblib hydra.launcher.n_jobs=2` runs the protocol's units (replicate x strategy,
continual_slam.cli.fanout) as the launcher's parallel jobs, in the sweep's folder, then the
merge job. The units pre-train once (the first takes the cache entry's lock, the others wait).
The same command again resumes: finished runs are only read, so only unfinished units work.
"""

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig

log = logging.getLogger(__name__)


@dataclass
class ProtocolUnitsSweeperConf:
    """Hydra's config node of the sweeper."""

    _target_: str = (
        "hydra_plugins.continual_slam_fanout.protocol_units_sweeper.ProtocolUnitsSweeper"
    )


ConfigStore.instance().store(
    group="hydra/sweeper", name="protocol_units", node=ProtocolUnitsSweeperConf
)


class ProtocolUnitsSweeper(Sweeper):
    """One job per protocol unit through the configured launcher, then the merge job."""

    def __init__(self) -> None:
        self.config: DictConfig | None = None
        self.launcher = None
        self.hydra_context: HydraContext | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config = config
        self.hydra_context = hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def sweep(self, arguments: list[str]) -> Any:
        assert self.config is not None and self.launcher is not None
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        swept = [o.input_line for o in parser.parse_overrides(arguments) if o.is_sweep_override()]
        if swept:
            raise ValueError(
                f"the protocol's fan-out runs one protocol; it cannot also sweep {swept} "
                "(run one fan-out per setting, each with its own hydra.sweep.dir)"
            )
        if self.config.get("protocol") is None:
            raise ValueError(
                "hydra/sweeper=protocol_units fans out a protocol: choose a protocol "
                "experiment (experiment=protocol, protocol_smoke, ...)"
            )
        from continual_slam.cli.fanout import merge_overrides, unit_overrides

        folder = Path(str(self.config.hydra.sweep.dir)).resolve()
        folder.mkdir(parents=True, exist_ok=True)
        units = unit_overrides(self.config, folder)
        log.info("protocol fan-out: %d units into %s, then the merge", len(units), folder)
        batch = [[*arguments, *unit] for unit in units]
        returns = [self.launcher.launch(batch, initial_job_idx=0)]
        for job in returns[0]:
            _ = job.return_value  # re-raises a unit's failure: no merge of a partial protocol
        merge = [[*arguments, *merge_overrides(folder)]]
        returns.append(self.launcher.launch(merge, initial_job_idx=len(batch)))
        _ = returns[1][0].return_value
        return returns
