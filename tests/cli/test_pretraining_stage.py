"""The stream's pre-training stage: short pre-training without weights, the replay seed, the
weights cache, and a resumed run that does not pre-train again."""

from __future__ import annotations

import dataclasses
import logging
import threading
from pathlib import Path
from unittest import mock

import pytest
import torch
from hydra.errors import InstantiationException
from omegaconf import open_dict
from tests.testing.cityscapes import FIRST_NS, write_snippet
from tests.testing.configs import compose_config

from continual_slam.deploy import pretraining
from continual_slam.deploy.adapt import run_adaptation
from continual_slam.deploy.pretraining import build_pretraining_triplets, pretraining_digest
from continual_slam.deploy.pretraining_options import WEIGHTS_UNCHANGED_BY, PretrainingOptions
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.networks.checkpoints import load_weights, save_weights
from continual_slam.run_lock import waiting_lock
from continual_slam.run_state import load_run_state

TINY = [
    "experiment=smoke",
    "logger=none",
    "dataset=toy",
    "stream=single",
    "dataset.num_frames=5",
    "dataset.height=32",
    "dataset.width=64",
    "adaptation.update_cycles=1",
    "pretraining.steps=2",
    "pretraining.batch_size=2",
    "outputs.figures=false",
]


def _config(tmp_path: Path, overrides: list[str] = (), scene_frames: int = 5):
    cfg = compose_config(
        "train", [*TINY, f"pretraining.cache_dir={tmp_path / 'cache'}", *overrides]
    )
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
        toy = {**cfg.dataset, "num_frames": 6, "environment": "pre"}
        cfg.stream.pretraining_scenes = [{**toy, "seed": 10}, {**toy, "seed": 11}]
        cfg.stream.scenes = [{**cfg.dataset, "num_frames": scene_frames, "environment": "new"}]
        cfg.pretraining.min_distance_m = 0.0  # every toy frame is a keyframe: 2 x 4 triplets
    return cfg


def _buffer_environments(run_dir: Path) -> list[str]:
    state, _ = load_run_state(run_dir / "state")
    return [environment for _, environment, _, _ in state["buffer"]["entries"]]


def test_a_run_without_weights_pretrains_and_seeds_the_buffer(tmp_path: Path):
    run_dir = tmp_path / "run"
    run_adaptation(_config(tmp_path, ["strategy=dual"]), run_dir)
    metadata = load_weights(run_dir / "pretrain" / "weights.pt", DepthNet(), PoseNet())
    assert metadata["stage"] == "pretrain" and metadata["global_step"] == 2
    assert metadata["environment"] == "pre" and metadata["triplets"] == 8
    assert len(list((tmp_path / "cache").glob("*.pt"))) == 1
    environments = _buffer_environments(run_dir)
    assert environments.count("pre") == 8 and environments.count("new") == 3
    state, progress = load_run_state(run_dir / "state")
    assert state["seen_environments"] == ["pre", "new"]
    assert progress.logger_step == 2 + 5  # pre-training steps, then one step per frame


def test_the_cache_gives_the_same_weights_without_training_again(tmp_path: Path, caplog):
    run_adaptation(_config(tmp_path, ["strategy=fixed"]), tmp_path / "first")
    with caplog.at_level(logging.INFO, logger="continual_slam.deploy.pretraining"):
        run_adaptation(_config(tmp_path, ["strategy=expert"]), tmp_path / "second")
    assert "from the cache" in caplog.text
    first = torch.load(tmp_path / "first/pretrain/weights.pt", weights_only=True)
    second = torch.load(tmp_path / "second/pretrain/weights.pt", weights_only=True)
    for key, value in first["depth_net"].items():
        assert torch.equal(value, second["depth_net"][key]), key
    # a damaged cache entry is retrained over, not trusted
    (cached,) = (tmp_path / "cache").glob("*.pt")
    cached.write_bytes(cached.read_bytes()[:1000])
    run_adaptation(_config(tmp_path, ["strategy=fixed"]), tmp_path / "third")
    third = torch.load(tmp_path / "third/pretrain/weights.pt", weights_only=True)
    assert all(torch.equal(v, third["depth_net"][k]) for k, v in first["depth_net"].items())
    load_weights(cached, DepthNet(), PoseNet())
    # a different pre-training setting is a different cache entry: its digest names the file
    # (each setting's digest: test_every_pretraining_option_but_the_listed_ones_changes_...)
    assert cached.stem == pretraining_digest(_config(tmp_path, ["strategy=fixed"]))[:16]


def test_a_run_needing_a_cache_entry_another_pre_trains_waits_and_reads_it(tmp_path: Path):
    """Parallel jobs (a sweep's, a protocol fan-out's) pre-train one cache entry once: a run
    that finds the entry's lock held waits, then takes the weights from the cache."""
    cfg = _config(tmp_path, ["strategy=fixed"])
    triplets, _ = build_pretraining_triplets(cfg)
    pretraining.pretrain_weights(cfg, triplets, tmp_path / "first", loggers=[])
    (cached,) = (tmp_path / "cache").glob("*.pt")
    aside = cached.rename(tmp_path / "aside.pt")  # as if another job had not finished yet
    trained: list = []
    results: list = []

    def second_job():
        def counted(*args, **kwargs):
            trained.append(args)

        with mock.patch.object(pretraining, "_pretrain", side_effect=counted):
            results.append(pretraining.pretrain_weights(cfg, triplets, tmp_path / "two", []))

    with waiting_lock(cached.with_suffix(".lock"), "the test's pre-training"):
        job = threading.Thread(target=second_job)
        job.start()
        job.join(timeout=2.0)
        assert job.is_alive(), "the second job did not wait for the lock"
        aside.rename(cached)  # the first job's weights arrive, then it lets go
    job.join(timeout=60.0)
    assert not trained and results == [tmp_path / "two" / "pretrain" / "weights.pt"]
    assert results[0].read_bytes() == cached.read_bytes()


def test_replicates_varying_the_seed_share_a_pretraining_that_fixes_its_own(tmp_path: Path):
    digest = {
        overrides: pretraining_digest(_config(tmp_path, list(overrides)))
        for overrides in [(), ("seed=1",), ("seed=1", "pretraining.seed=0")]
    }
    assert digest[("seed=1",)] != digest[()], "by default the run's seed seeds the pre-training"
    assert digest[("seed=1", "pretraining.seed=0")] == digest[()]


def test_the_intra_op_thread_count_is_part_of_the_pretraining_digest(tmp_path: Path):
    cfg = _config(tmp_path, [])
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = pretraining_digest(cfg)
        torch.set_num_threads(2)
        two = pretraining_digest(cfg)
    finally:
        torch.set_num_threads(threads)
    assert one != two, "weights pre-trained with another thread count differ in their floats"


#: for every PretrainingOptions field, a value other than the test config's (a new field
#: without one fails the test below, so whether it enters the digest is decided for it)
OTHER_VALUE = {
    "run": "always",
    "seed": 7,
    "steps": 3,
    "batch_size": 3,
    "min_distance_m": 0.5,
    "automask_warmup_steps": 1,
    "augmentation": None,
    "log_images_every_n_steps": 5,
    "optimizer": {"_target_": "torch.optim.SGD", "_partial_": True, "lr": 0.1},
    "lr_scheduler": {"_target_": "torch.optim.lr_scheduler.StepLR", "_partial_": True},
    "seed_buffer": False,
    "buffer_samples": 2,
    "cache": False,
    "cache_dir": "/elsewhere",
}


def test_every_pretraining_option_but_the_listed_ones_changes_the_cache_digest(tmp_path: Path):
    assert set(OTHER_VALUE) == {f.name for f in dataclasses.fields(PretrainingOptions)}
    base = pretraining_digest(_config(tmp_path))
    for name, value in OTHER_VALUE.items():
        cfg = _config(tmp_path)
        cfg.pretraining[name] = value
        changed = pretraining_digest(cfg) != base
        assert changed == (name not in WEIGHTS_UNCHANGED_BY), name


def test_given_weights_skip_pretraining_but_still_seed_the_buffer(tmp_path: Path):
    weights = tmp_path / "given.pt"
    save_weights(weights, DepthNet(), PoseNet())
    run_dir = tmp_path / "run"
    cfg = _config(tmp_path, ["strategy=general", f"model.weights.path={weights}"])
    run_adaptation(cfg, run_dir)
    assert not (run_dir / "pretrain").exists()
    assert _buffer_environments(run_dir).count("pre") == 8


def test_the_seed_can_be_limited_or_switched_off(tmp_path: Path):
    # general: one network with dual's replay buffer (the seeding does not depend on the learners)
    limited = _config(tmp_path, ["strategy=general", "pretraining.buffer_samples=3"])
    run_adaptation(limited, tmp_path / "limited")
    assert _buffer_environments(tmp_path / "limited").count("pre") == 3
    off = _config(tmp_path, ["strategy=general", "pretraining.seed_buffer=false"])
    run_adaptation(off, tmp_path / "off")
    assert "pre" not in _buffer_environments(tmp_path / "off")


def test_a_run_failed_after_pretraining_starts_over_without_pretraining_again(
    tmp_path: Path, monkeypatch
):
    """No state before the first scene; the run folder's pre-trained weights are kept by
    their digest, also without the cache."""
    run_dir = tmp_path / "run"
    with pytest.raises(InstantiationException, match="at least 3 frames"):  # scene 1 fails
        run_adaptation(_config(tmp_path, ["strategy=dual"], scene_frames=2), run_dir)
    assert load_run_state(run_dir / "state") is None
    assert (run_dir / "pretrain" / "weights.pt").is_file()

    def no_pretraining(*args, **kwargs):
        raise AssertionError("a resumed run must not pre-train again")

    import continual_slam.deploy.pretraining as pretraining

    monkeypatch.setattr(pretraining, "PretrainModule", no_pretraining)
    run_adaptation(_config(tmp_path, ["strategy=dual", "pretraining.cache=false"]), run_dir)
    assert _buffer_environments(run_dir).count("pre") == 8


@pytest.mark.parametrize(
    "override, message",
    [
        ("pretraining.run=sometimes", "pretraining.run must be auto, always or never"),
        ("pretraining.steps=0", "pretraining.steps and pretraining.batch_size"),
    ],
)
def test_bad_pretraining_settings_are_refused_before_any_work(tmp_path, override, message):
    with pytest.raises(ValueError, match=message):
        run_adaptation(_config(tmp_path, [override]), tmp_path / "run")
    assert not (tmp_path / "run" / "state").exists()


def test_a_snippet_collection_expands_into_one_scene_per_snippet(tmp_path: Path):
    root = tmp_path / "cityscapes"
    write_snippet(root, "aachen", "000000", range(0, 5))
    write_snippet(root, "aachen", "000000", range(30, 34), first_ns=FIRST_NS + 10**11)
    write_snippet(root, "bochum", "000002", range(0, 3), first_ns=FIRST_NS + 2 * 10**11)
    size = {"height": 12, "width": 32}
    cfg = _config(tmp_path)
    with open_dict(cfg):
        cfg.stream.pretraining_scenes = [
            {
                "_target_": "continual_slam.data.cityscapes.CityscapesSequences",
                "root": str(root),
                "cities": ["aachen"],
                **size,
            },
            {
                "_target_": "continual_slam.data.cityscapes.CityscapesSnippet",
                "root": str(root),
                "split": "train",
                "city": "bochum",
                "sequence": "000002",
                **size,
            },
        ]
    triplets, environment = build_pretraining_triplets(cfg)
    assert environment == "cityscapes"
    assert [scene.scene_name for scene in triplets.scenes] == [
        "cityscapes_aachen_000000_000000",
        "cityscapes_aachen_000000_000030",
        "cityscapes_bochum_000002_000000",
    ]
    assert len(triplets) == 3 + 2 + 1  # frames 0-4 and 30-33 never form a triplet together
