"""Which settings of `python train.py`'s config change a run's results: its fingerprint.

Everything in the resolved config counts except the keys in `NEUTRAL_KEYS` (with what lies below
them) and any `cache_dir` / `storage_dir` (where files are kept, not what they hold): loggers,
progress bars, output toggles, checks, caches, memory and loading options, in-scene checkpoint
frequency. Every other key counts, a new option included, unless listed here. A weights file
(`model.weights.path`, any `*weights_path`) counts by its content's SHA-256, not its path, so
moved weights resume and replaced ones are refused. `continual_slam.run_fingerprint` stores the
fingerprint with the run's state and compares it on resume.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from continual_slam.run_fingerprint import RunFingerprint

#: keys (dotted) that do not change a run's results
NEUTRAL_KEYS = frozenset(
    {
        "logger",
        "outputs",
        "viewer",
        "checks",
        "resume",
        "protocol",  # the protocol's own bookkeeping; each of its runs has its settings elsewhere
        "hydra",
        "trainer.enable_progress_bar",
        "trainer.enable_model_summary",
        "trainer.log_every_n_steps",
        "pretraining.cache",
        "pretraining.log_images_every_n_steps",
        "adaptation.num_workers",
        "adaptation.checkpoint_every_frames",
        "adaptation.mmap_threshold_bytes",
        "adaptation.release_heap_after_scene",
    }
)
#: last key components that name where files are kept
NEUTRAL_NAMES = frozenset({"cache_dir", "storage_dir"})


def is_neutral(key: str, extra: Iterable[str] = ()) -> bool:
    """Whether the dotted `key` leaves results unchanged (NEUTRAL_KEYS, NEUTRAL_NAMES, `extra`)."""
    return key in NEUTRAL_KEYS or key in extra or key.rsplit(".", 1)[-1] in NEUTRAL_NAMES


def is_weights_key(key: str) -> bool:
    last = key.rsplit(".", 1)[-1]
    return last.endswith("weights_path") or key.endswith("weights.path")


def file_digest(path: str) -> str:
    """ "sha256:<hex>" of a file's content, of a folder's files (relative names and contents),
    or "missing: <path>"."""
    location = Path(path).expanduser()
    digest = hashlib.sha256()
    if location.is_file():
        files = [("", location)]  # the content alone: a moved or renamed file is the same
    elif location.is_dir():
        files = sorted(
            (str(p.relative_to(location)), p) for p in location.rglob("*") if p.is_file()
        )
    else:
        return f"missing: {path}"
    for name, file in files:
        digest.update(name.encode() + b"\0")
        with open(file, "rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
    return f"sha256:{digest.hexdigest()}"


def config_fingerprint(
    cfg: DictConfig | Mapping, also_neutral: Iterable[str] = ()
) -> RunFingerprint:
    """The fingerprint of a composed train.py config (or of its resolved plain container):
    its result-changing settings resolved (neutral ones are not even resolved: a logger's
    `${hydra:...}` outside a Hydra job), weights files by content. `also_neutral`: further
    keys the caller does not use (a live session's `stream`, `dataset`)."""
    extra = frozenset(also_neutral)

    def neutral(key: str) -> bool:
        return is_neutral(key, extra)

    def resolved(node, prefix: str):
        if isinstance(node, DictConfig | ListConfig):
            keys = list(node) if isinstance(node, DictConfig) else range(len(node))
            children = {
                key: "???" if OmegaConf.is_missing(node, key) else resolved(node[key], name)
                for key in keys
                if not neutral(name := f"{prefix}.{key}" if prefix else str(key))
            }
            return children if isinstance(node, DictConfig) else list(children.values())
        return node

    fingerprint = RunFingerprint.from_nested(resolved(cfg, ""), neutral)
    settings = {
        key: file_digest(value) if is_weights_key(key) and isinstance(value, str) else value
        for key, value in fingerprint.settings.items()
    }
    return RunFingerprint(settings)
