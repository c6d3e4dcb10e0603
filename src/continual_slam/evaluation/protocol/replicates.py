"""Replicates of the protocol: replicate r deploys other scene instances with seed `seed + r`.

`protocol.replicate_scenes` lists, per replicate, what changes in each deployment scene's
config: an int sets the scene's `scene` (the synthetic world's scene index, so another street
and route), a mapping is merged into the scene's config (any field: `sequence`, `first_frame`,
a toy scene's `seed`). An empty list keeps `protocol.scenes` for every replicate, so replicates
differ only in the seed (real data, which has one instance per scene name); otherwise it needs
at least `protocol.replicates` entries, and an entry must not leave out a scene.
`summary_record` is how protocol.json stores one number over the replicates.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from omegaconf import DictConfig, OmegaConf

from continual_slam.evaluation.statistics import summarize


@dataclass(frozen=True)
class Replicate:
    """Replicate `index`: its seed, each scene's resolved config and what the replicate changed
    in it (empty where only the seed varies)."""

    index: int
    seed: int
    scene_cfgs: dict[str, dict]
    overrides: dict[str, dict]

    @property
    def folder(self) -> str:
        return f"replicate_{self.index}"


def varies(protocol: DictConfig) -> str:
    """What differs between replicates: "scenes and seed" or "seed"."""
    return "scenes and seed" if list(protocol.replicate_scenes) else "seed"


def _override(value) -> dict:
    if isinstance(value, int) and not isinstance(value, bool):
        return {"scene": int(value)}
    if isinstance(value, Mapping):
        return dict(value)
    raise ValueError(
        f"a protocol.replicate_scenes entry must be a scene index or a mapping, got {value!r}"
    )


def replicates(cfg: DictConfig, count: int | None = None) -> list[Replicate]:
    """The first `count` replicates (protocol.replicates when None) of `cfg`'s protocol (its
    options complete: deploy.protocol_options.ProtocolOptions)."""
    protocol = cfg.protocol
    count = int(protocol.replicates) if count is None else int(count)
    table = [
        OmegaConf.to_container(entry, resolve=True) if isinstance(entry, DictConfig) else entry
        for entry in protocol.replicate_scenes
    ]
    if table and len(table) < count:
        raise ValueError(
            f"protocol.replicates={count} but protocol.replicate_scenes lists {len(table)} "
            "replicates: add entries, or empty the list to vary only the seed"
        )
    names = [str(name) for name in protocol.scenes]
    out = []
    for r in range(count):
        entry = dict(table[r]) if table else {}
        unknown = sorted(set(entry) - set(names))
        missing = sorted(set(names) - set(entry)) if table else []
        if unknown or missing:
            raise ValueError(
                f"protocol.replicate_scenes[{r}] must name every scene of protocol.scenes "
                f"({names}): unknown {unknown}, missing {missing}"
            )
        overrides = {name: _override(entry[name]) for name in entry}
        scene_cfgs = {}
        for name in names:
            base = OmegaConf.to_container(protocol.scenes[name], resolve=True)
            scene_cfgs[name] = {**base, **overrides.get(name, {})}
        out.append(Replicate(r, int(cfg.seed) + r, scene_cfgs, overrides))
    return out


def replicate_config(cfg: DictConfig, replicate: Replicate) -> DictConfig:
    """`cfg` with the replicate's seed and scenes (the protocol node kept for the runner)."""
    container = OmegaConf.to_container(cfg, resolve=False)
    container["seed"] = replicate.seed
    container["protocol"]["scenes"] = replicate.scene_cfgs
    return OmegaConf.create(container)


def summary_record(values: Sequence[float | None]) -> dict:
    """One number over the replicates as protocol.json stores it: every replicate's value (None
    where it has none), how many are present, their mean, sample std and 95 % Student-t
    interval (None where undefined)."""
    stats = summarize(values)
    return {
        "values": [None if v is None else float(v) for v in values],
        "n": stats.n,
        "mean": stats.mean,
        "std": stats.std,
        "ci95": None if stats.ci95 is None else list(stats.ci95),
    }
