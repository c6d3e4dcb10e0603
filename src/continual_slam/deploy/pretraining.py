"""The stream's first stage: a short pre-training and the replay seed (paper: Cityscapes).

`python train.py` starts from nothing: without `model.weights` the networks are pre-trained on
the stream's pre-training scenes (`stream.pretraining_scenes`) for `pretraining.steps` steps
before the first deployment, and whatever the weights, those scenes' triplets seed the replay
buffer under their environment label. Pre-trained weights are cached by a digest of everything
that determines them, so runs that differ only in strategy or buffer share one pre-training.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.data.triplets import SceneTriplets
from continual_slam.data.types import collate_triplets
from continual_slam.deploy.build import build_networks, build_trainer
from continual_slam.deploy.config_schema import pretraining_options
from continual_slam.deploy.pretraining_options import WEIGHTS_UNCHANGED_BY, PretrainingOptions
from continual_slam.lit.pretrain import PretrainModule
from continual_slam.networks.checkpoints import load_weights, save_weights
from continual_slam.networks.state_dicts import torch_load
from continual_slam.run_lock import waiting_lock

log = logging.getLogger(__name__)

#: bump when the pre-training procedure changes what it produces for the same config
PRETRAINING_VERSION = 3


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "continual_slam" / "pretrained"


def pretraining_scene_configs(cfg: DictConfig) -> list:
    return list(cfg.stream.get("pretraining_scenes") or [])


def wants_pretraining(cfg: DictConfig) -> bool:
    """Whether this fresh run pre-trains: `always`, or `auto` without given weights."""
    choice = pretraining_options(cfg).run
    if choice == "never" or not pretraining_scene_configs(cfg):
        return False
    weights = cfg.model.get("weights")
    has_weights = weights is not None and bool(weights.get("path"))
    return choice == "always" or not has_weights


def build_pretraining_triplets(cfg: DictConfig) -> tuple[SceneTriplets, str]:
    """Keyframe triplets of the pre-training scenes and their (single) environment label.

    An entry that builds a collection with `snippets` (e.g. `CityscapesSequences`) contributes
    each snippet as its own scene, so no triplet spans two snippets.
    """
    scenes = []
    for scene_cfg in pretraining_scene_configs(cfg):
        built = instantiate(scene_cfg)
        scenes.extend(built.snippets if hasattr(built, "snippets") else [built])
    environments = sorted({str(scene.environment) for scene in scenes})
    if len(environments) != 1:
        raise ValueError(
            f"stream.pretraining_scenes must come from one environment, got {environments}"
        )
    triplets = SceneTriplets(scenes, min_distance_m=pretraining_options(cfg).min_distance_m)
    return triplets, environments[0]


def pretraining_digest(cfg: DictConfig) -> str:
    """Digest of what determines the pre-trained weights: the model, the loss, the scenes
    (without their cache paths), every `PretrainingOptions` field but `WEIGHTS_UNCHANGED_BY`,
    and the intra-op thread count (it changes how sums are split, so the floats); not the
    strategy or the buffer."""

    def without_cache_dirs(node):
        if isinstance(node, dict):
            return {k: without_cache_dirs(v) for k, v in node.items() if k != "cache_dir"}
        if isinstance(node, list):
            return [without_cache_dirs(v) for v in node]
        return node

    options = asdict(pretraining_options(cfg))
    determining = {
        "version": PRETRAINING_VERSION,
        "seed": options.pop("seed"),
        "intra_op_threads": torch.get_num_threads(),
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "loss": OmegaConf.to_container(cfg.loss, resolve=True),
        "scenes": without_cache_dirs(
            OmegaConf.to_container(cfg.stream.pretraining_scenes, resolve=True)
        ),
        "pretraining": {k: v for k, v in options.items() if k not in WEIGHTS_UNCHANGED_BY},
    }
    text = json.dumps(determining, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


#: beside a run's pre-trained weights: how long the training took and when it ended ({"digest",
#: "global_step", "seconds", "ended_unix"}), written where it trained (weights taken from the
#: cache come without one)
PRETRAINING_RECORD = "pretraining.json"


@dataclass(frozen=True)
class PretrainingTime:
    """The pre-trainings a folder ran: their training time in all (`seconds`, 0 where the
    weights all came from the cache) and each as a call record {"ended_unix", "seconds"}
    (`calls`, deploy.run_time; None where one was written by a version that kept no end time)."""

    seconds: float
    calls: list[dict] | None


def pretraining_time(folder: Path) -> PretrainingTime:
    """Every pre-training record in `folder`, at any depth (a protocol's shared one and its
    replicates' own), read once."""
    records = [json.loads(p.read_text()) for p in sorted(Path(folder).rglob(PRETRAINING_RECORD))]
    seconds = sum(float(record.get("seconds") or 0.0) for record in records)
    if any("ended_unix" not in record for record in records):
        return PretrainingTime(seconds, None)
    return PretrainingTime(
        seconds, [{"ended_unix": r["ended_unix"], "seconds": r["seconds"]} for r in records]
    )


def pretrain_weights(
    cfg: DictConfig, triplets: SceneTriplets, output_dir: Path, loggers: list
) -> Path:
    """Pre-train fresh networks (from `cfg.model`) for `pretraining.steps` steps; returns the
    weights file `output_dir/pretrain/weights.pt`, kept when an earlier start of this run wrote
    it with the same settings (its metadata's digest; a run saves no state before its first
    scene, so one that failed after its pre-training starts over without pre-training
    again), else taken from the cache when it holds them."""
    options = pretraining_options(cfg)
    target = output_dir / "pretrain" / "weights.pt"
    digest = pretraining_digest(cfg)
    if _weights_digest(target) == digest:
        log.info("pre-trained weights from this run folder's earlier start: %s", target)
        return target
    cached = (
        Path(options.cache_dir).expanduser() if options.cache_dir else default_cache_dir()
    ) / f"{digest[:16]}.pt"
    if not options.cache:
        return _pretrain(cfg, options, triplets, output_dir, loggers, digest, target, cache=None)
    # one process pre-trains a cache entry; another run that needs it at the same time (a
    # sweep's or a protocol fan-out's parallel jobs) waits and then reads it from the cache
    with waiting_lock(cached.with_suffix(".lock"), f"the pre-training of {cached.name}"):
        if cached.is_file():
            try:
                load_weights(cached, *build_networks(cfg.model))
            except (ValueError, RuntimeError, OSError) as error:
                log.warning("ignoring the unreadable cached weights %s: %s", cached, error)
            else:
                # atomic: protocol runs sharing one folder may read `target` while another copies
                atomic_write_bytes(target, cached.read_bytes())
                log.info("pre-trained weights from the cache %s", cached)
                return target
        return _pretrain(cfg, options, triplets, output_dir, loggers, digest, target, cache=cached)


def _pretrain(
    cfg: DictConfig,
    options: PretrainingOptions,
    triplets: SceneTriplets,
    output_dir: Path,
    loggers: list,
    digest: str,
    target: Path,
    cache: Path | None,
) -> Path:
    """Pre-train and write `target` (and `cache` unless None) with `digest` in the metadata."""
    steps = options.steps
    environment = getattr(triplets.scenes[0], "environment", "?")
    log.info("pre-training %d steps on %d %s triplets", steps, len(triplets), environment)
    seed = options.seed
    L.seed_everything(seed, workers=True, verbose=False)
    depth_net, pose_net = build_networks(cfg.model)
    module = PretrainModule(
        depth_net,
        pose_net,
        loss=instantiate(cfg.loss),
        optimizer=instantiate(options.optimizer),
        lr_scheduler=instantiate(options.lr_scheduler) if options.lr_scheduler else None,
        lr_scheduler_interval="step",
        log_images_every_n_steps=options.log_images_every_n_steps,
        automask_warmup_steps=options.automask_warmup_steps,
        augmentation=instantiate(options.augmentation) if options.augmentation else None,
        augmentation_seed=seed,
    )
    loader = DataLoader(
        triplets,
        batch_size=options.batch_size,
        shuffle=True,
        collate_fn=collate_triplets,
        generator=torch.Generator().manual_seed(seed),
    )
    trainer = build_trainer(
        cfg.trainer,
        output_dir / "pretrain",
        progress_label=f"pre-training on {environment} ({steps} steps)",
        logger=loggers or False,
        max_steps=steps,
        max_epochs=-1,
        enable_checkpointing=False,
    )
    started = time.perf_counter()
    trainer.fit(module, train_dataloaders=loader)
    seconds = time.perf_counter() - started
    log.info("pre-trained %d steps in %.0f s", trainer.global_step, seconds)
    metadata = {
        "stage": "pretrain",
        "environment": environment,
        "triplets": len(triplets),
        "global_step": trainer.global_step,
        "digest": digest,
    }
    save_weights(target, depth_net, pose_net, metadata=metadata)
    record = {
        "digest": digest,
        "global_step": trainer.global_step,
        "seconds": seconds,
        "ended_unix": time.time(),
    }
    atomic_write_bytes(target.parent / PRETRAINING_RECORD, (json.dumps(record) + "\n").encode())
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        save_weights(cache, depth_net, pose_net, metadata=metadata)
    return target


def _weights_digest(path: Path) -> str | None:
    """The pre-training digest in a weights file's metadata (None: no readable file)."""
    if not path.is_file():
        return None
    try:
        saved = torch_load(path)
    except (ValueError, OSError) as error:
        log.warning("ignoring the unreadable pre-trained weights %s: %s", path, error)
        return None
    metadata = saved.get("metadata") if isinstance(saved, dict) else None
    return metadata.get("digest") if isinstance(metadata, dict) else None


def evenly_spaced(triplets: SceneTriplets, count: int | None) -> list:
    """At most `count` triplets spread evenly over the dataset (all when count is None)."""
    if count is None or count >= len(triplets):
        return [triplets[i] for i in range(len(triplets))]
    if count < 1:
        raise ValueError(f"pretraining.buffer_samples must be at least 1 or null, got {count}")
    step = len(triplets) / count
    return [triplets[int(i * step)] for i in range(count)]
