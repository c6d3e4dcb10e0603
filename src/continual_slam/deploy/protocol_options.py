"""The evaluation protocol's options: one typed definition, the checks that need nothing else.

`ProtocolOptions` is the `protocol:` node of the protocol experiments (registered in Hydra's
ConfigStore as `protocol/base`, composed by conf/experiment/protocol.yaml and
protocol_real.yaml), so a wrong type or an unknown key fails at composition, naming the key,
and `deploy.protocol` reads it typed (`config_schema.protocol_options`). What defines a protocol
(its scenes, streams, strategies, segment lengths, figure) has no default: an experiment states
it. Checks that need the strategy configs or `adaptation` stay in `deploy.protocol`.
Like `continual_slam.adaptation.options`, the module imports nothing heavy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING


@dataclass
class RetentionFigureOptions:
    """Fig. 5 and 6: the last scene of `stream` (scene names), frames up to `frames`."""

    stream: list[str] = MISSING
    frames: int = MISSING


@dataclass
class AblationOptions:
    """Table 5: `strategy` at each c of `update_cycles`, then with adaptive cycles (at most
    `adaptation.update_cycles`) at each of `adaptive_thresholds`, on each of `streams`; on the
    first `replicates` replicates (None: all; 0: no Table 5)."""

    strategy: str = "dual"
    update_cycles: list[int] = field(default_factory=list)
    adaptive_thresholds: list[float] = field(default_factory=list)
    streams: list[list[str]] = field(default_factory=list)
    replicates: int | None = None

    def __post_init__(self) -> None:
        if any(c < 1 for c in self.update_cycles):
            raise ValueError(
                f"protocol.ablation.update_cycles must be at least 1, got {self.update_cycles}"
            )
        thresholds = self.adaptive_thresholds
        if any(not t >= 0 for t in thresholds) or len(set(thresholds)) != len(thresholds):
            raise ValueError(
                f"protocol.ablation.adaptive_thresholds must be distinct and >= 0, got {thresholds}"
            )
        if (self.update_cycles or thresholds) and not self.streams:
            raise ValueError(
                "protocol.ablation.update_cycles and adaptive_thresholds need "
                "protocol.ablation.streams"
            )
        if self.replicates is not None and self.replicates < 0:
            raise ValueError(
                f"protocol.ablation.replicates must be >= 0 or null, got {self.replicates}"
            )


@dataclass
class FanoutOptions:
    """One job of a protocol fanned out over parallel jobs (the `protocol_units` sweeper sets
    these; `python train.py -m experiment=<protocol> hydra/launcher=joblib`).

    - `folder`: the protocol's folder that every job shares (the sweep's folder); None: the
      job's own output folder, as a protocol run in one process.
    - `replicate` and `strategy`: a unit: only this replicate's runs of this strategy (its
      ablation variants too), and no protocol.json; both or neither.
    - `merge`: the last job: deploys nothing, refuses runs that are not finished (naming their
      units) and writes protocol.json, the tables and the figures.
    """

    folder: str | None = None
    replicate: int | None = None
    strategy: str | None = None
    merge: bool = False

    def __post_init__(self) -> None:
        if (self.replicate is None) != (self.strategy is None):
            raise ValueError(
                "protocol.fanout.replicate and protocol.fanout.strategy name one unit "
                "together: give both or neither"
            )
        if self.merge and self.replicate is not None:
            raise ValueError("protocol.fanout.merge is the job after the units, not a unit")
        if (self.merge or self.replicate is not None) and not self.folder:
            raise ValueError("a unit or the merge of a fan-out needs protocol.fanout.folder")


@dataclass
class ProtocolOptions:
    """The paper's evaluation protocol over named deployment scenes.

    - `pretraining`: the name the streams give `stream.pretraining_scenes` (the paper's c).
    - `scenes`: the deployment scenes by name, each a dataset config.
    - `adaptation_scenes`: AQ's streams are the pre-training then every ordering of these;
      `retention_sequence`: RQ's prefixes that revisit an environment.
    - `strategies`: the strategies (conf/strategy names) deployed over every stream.
    - `segment_lengths_m`: the KITTI-style segments of t_err and r_err.
    - `retention_figure`, `ablation`: Fig. 5 / 6 and Table 5.
    - `replicates`: how many replicates; `replicate_scenes[r]` gives replicate r's scene index
      (or a mapping merged into the scene's config) per name, an empty list keeps `scenes`, so
      replicates differ only in the seed (`seed + r`).
    - `replicate_pretraining`: pre-train per replicate with its seed (else one shared).
    - `prune_states`: delete a run's strategy.pt once no run is left to continue from it.
    - `reference_strategy`: the paired-difference table's, this strategy minus each other one.
    - `fanout`: set in the jobs of a fan-out over parallel jobs (FanoutOptions).
    """

    pretraining: str = MISSING
    scenes: dict[str, Any] = MISSING
    adaptation_scenes: list[str] = MISSING
    retention_sequence: list[str] = MISSING
    strategies: list[str] = MISSING
    segment_lengths_m: list[float] = MISSING
    retention_figure: RetentionFigureOptions = field(default_factory=RetentionFigureOptions)
    ablation: AblationOptions = field(default_factory=AblationOptions)
    replicates: int = 1
    replicate_scenes: list[Any] = field(default_factory=list)
    replicate_pretraining: bool = False
    prune_states: bool = False
    reference_strategy: str = "dual"
    fanout: FanoutOptions = field(default_factory=FanoutOptions)

    def __post_init__(self) -> None:
        if not self.strategies or len(set(self.strategies)) != len(self.strategies):
            raise ValueError(
                f"protocol.strategies must name distinct strategies, got {self.strategies}"
            )
        if not self.segment_lengths_m or min(self.segment_lengths_m) <= 0:
            raise ValueError(
                f"protocol.segment_lengths_m must be positive, got {self.segment_lengths_m}"
            )
        if self.replicates < 1:
            raise ValueError(f"protocol.replicates must be at least 1, got {self.replicates}")
