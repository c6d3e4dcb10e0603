"""protocol.json as one type: `ProtocolResult` (the run) and `ReplicateResult` (one replicate).

`deploy.protocol.run_protocol` builds a ProtocolResult and writes it; every reader (the tables,
the figures, the comparison of two runs, `cslam results render`) gets one from `read`, which
checks the schema version (`format`) and the keys and names the file when either is wrong.
The nested records (a replicate's errors and scores per strategy and stream, the ablation's
rows, the depth-forgetting section, the run records, the summary) stay JSON mappings, each
described by the module that makes it (measure, deploy.protocol, forgetting, replicates).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.errors import InputFileError

#: the schema version written to protocol.json's `format`
PROTOCOL_FORMAT = 4
#: the versions read: an older one lacks the keys added after it (they read as None, and the
#: result writes back in its own format, without them)
READ_FORMATS = (2, 3, 4)
#: the keys each format added
ADDED_IN_FORMAT = {3: ("pretraining_seconds", "compute_seconds"), 4: ("elapsed_seconds",)}


def _newer_keys(version: int) -> set[str]:
    """The keys that formats after `version` added."""
    return {key for added, keys in ADDED_IN_FORMAT.items() if added > version for key in keys}


@dataclass(frozen=True)
class ReplicateResult:
    """One replicate's entry of protocol.json.

    scenes: {scene name: {"environment", "scene_name", "changed", "heading_change_deg"}};
    errors: {strategy: {"a -> b": {"t_err_percent", "r_err_deg_per_100m", ...}}};
    scores: {strategy: {"aq_trans", "aq_rot", "rq_trans", "rq_rot"} or None};
    figures: the numbers of Fig. 5 / 6 (stream, ground_truth_xz, trajectory_xz,
    relative_step_error_percent); ablation_rows: Table 5's rows, where this replicate ran it.
    """

    replicate: int
    seed: int
    scenes: dict[str, dict]
    pretrained_weights: str | None
    errors: dict[str, dict]
    scores: dict[str, dict | None]
    figures: dict
    ablation_rows: list[dict] | None = None

    def to_dict(self) -> dict:
        content = dataclasses.asdict(self)
        if self.ablation_rows is None:
            del content["ablation_rows"]
        return content


@dataclass(frozen=True)
class ProtocolResult:
    """Everything a protocol run measured (protocol.json): the provenance (git, command, config,
    wall_seconds: the last call's time; compute_seconds: the whole run's, every call on every run
    folder and the pre-training included, parallel jobs' times added; pretraining_seconds: its
    part, 0 where the weights came from the cache; elapsed_seconds: the time during which any of
    that work or the last call ran, gaps between calls left out, None where a run folder is from
    a version that kept no call times), what ran (strategies, streams, segment lengths, update
    cycles), one ReplicateResult per replicate, the ablation and depth-forgetting sections (None
    where the run had none), the run records and the summary over the replicates."""

    git: dict
    command: str | None
    pretraining: str
    replicates_vary: str
    replicate_pretraining: bool
    segment_lengths_m: list[float]
    update_cycles: int
    strategies: list[str]
    reference_strategy: str
    non_adapting_strategies: list[str]
    aq_streams: list[list[str]]
    rq_pairs: list[list[list[str]]]
    table_rows: list[list]
    pretrained_weights: str | None
    replicates: list[ReplicateResult]
    ablation: dict | None
    runs: list[dict]
    config: dict
    summary: dict
    wall_seconds: float
    depth_forgetting: dict | None = None
    pretraining_seconds: float | None = None
    compute_seconds: float | None = None
    elapsed_seconds: float | None = None
    format: int = field(default=PROTOCOL_FORMAT)

    def to_dict(self) -> dict:
        """protocol.json's content: `format` first, the replicates as their dicts."""
        content = {"format": self.format}
        newer = _newer_keys(self.format)
        for f in dataclasses.fields(self):
            if f.name == "format" or f.name in newer:
                continue
            value = getattr(self, f.name)
            if f.name == "replicates":
                value = [replicate.to_dict() for replicate in value]
            content[f.name] = value
        return content

    def write(self, path: Path) -> None:
        """Write as JSON (indented, atomically: a reader never sees half a file)."""
        atomic_write_bytes(path, (json.dumps(self.to_dict(), indent=2) + "\n").encode())

    @classmethod
    def from_dict(cls, content: Mapping[str, Any], source: str = "protocol.json") -> ProtocolResult:
        """The result of protocol.json's content; InputFileError naming `source` for another
        schema version, a missing key or an unknown one."""
        if not isinstance(content, Mapping):
            raise InputFileError(f"{source}: not a protocol result (a JSON object is expected)")
        version = content.get("format")
        if version not in READ_FORMATS:
            raise InputFileError(
                f"{source}: protocol result format {version!r}, this version of continual_slam "
                f"reads formats {', '.join(map(str, READ_FORMATS))} (re-run the protocol to "
                "write it)"
            )
        values = dict(content)
        if newer := sorted(_newer_keys(version) & set(values)):
            raise InputFileError(f"{source}: format {version} has no {', '.join(newer)}")
        values["replicates"] = [
            _replicate(entry, f"{source}: replicates[{i}]")
            for i, entry in enumerate(content.get("replicates") or [])
        ]
        return _construct(cls, values, source)

    @classmethod
    def read(cls, path: Path) -> ProtocolResult:
        """protocol.json at `path`; InputFileError naming it where it is not one."""
        try:
            content = json.loads(Path(path).read_text())
        except json.JSONDecodeError as error:
            raise InputFileError(f"{path}: not valid JSON ({error})") from None
        return cls.from_dict(content, str(path))


def _replicate(entry: Any, source: str) -> ReplicateResult:
    if not isinstance(entry, Mapping):
        raise InputFileError(f"{source}: a replicate's entry must be a JSON object")
    return _construct(ReplicateResult, dict(entry), source)


def _construct(cls: type, values: dict, source: str):
    names = {f.name for f in dataclasses.fields(cls)}
    required = {
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    }
    if missing := sorted(required - set(values)):
        raise InputFileError(f"{source}: missing {', '.join(missing)}")
    if unknown := sorted(set(values) - names):
        raise InputFileError(f"{source}: unknown {', '.join(unknown)}")
    return cls(**values)
