"""The deployment job end to end: outputs, state, resume and config validation."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import open_dict
from tests.testing.configs import compose_config

from continual_slam.adaptation.fast_path import FastPathOptions
from continual_slam.deploy.adapt import build_adaptation_loss, run_adaptation
from continual_slam.deploy.config_schema import adaptation_options
from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.run_state import load_run_state

TWO_SCENES = [
    "experiment=smoke",
    "dataset=toy",
    "stream=single",
    "logger=none",
    "adaptation.update_cycles=2",
    "dataset.num_frames=6",
    "dataset.height=32",
    "dataset.width=64",
]


def _config(overrides: list[str], scene_seeds=(0, 1), figures: bool = False):
    cfg = compose_config("train", overrides)
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
        cfg.outputs.figures = figures
        cfg.stream.scenes = [
            {**cfg.dataset, "seed": s, "environment": f"env{s}"} for s in scene_seeds
        ]
    return cfg


def test_two_scene_stream_writes_outputs_and_state(tmp_path: Path):
    cfg = _config(TWO_SCENES + ["strategy=dual"], figures=True)
    summary_path = run_adaptation(cfg, tmp_path, command="python train.py (test)")
    content = json.loads(summary_path.read_text())
    summary = content["scenes"]
    assert [row["scene"] for row in summary] == ["00_env0_toy_00", "01_env1_toy_01"]
    assert content["command"] == "python train.py (test)" and content["wall_seconds"] > 0
    assert set(content["git"]) == {"commit", "dirty"}
    assert (tmp_path / "summary.png").stat().st_size > 0
    for row in summary:
        folder = tmp_path / "scenes" / row["scene"]
        trajectory = (folder / "trajectory.txt").read_text().splitlines()
        indices = (folder / "frame_indices.txt").read_text().split()
        metrics = json.loads((folder / "metrics.json").read_text())
        assert len(trajectory) == len(indices) == metrics["frames_used"] == 6
        assert all(len(line.split()) == 12 for line in trajectory)
        assert metrics["t_err_percent"] is None  # a few metres: no 100 m segment
        assert metrics["ate_m"] >= 0 and metrics["frames_skipped"] == 0
        assert metrics["path_length_ratio"] >= 0 and metrics["heading_change_deg"] >= 0
        ground_truth = read_kitti_poses(folder / "ground_truth.txt")
        assert len(ground_truth) == len(trajectory)
        assert np.allclose(ground_truth[0], np.eye(4), atol=1e-9)  # where the estimate starts
        assert (folder / "trajectory.png").stat().st_size > 0
        frames = list(csv.DictReader((folder / "frames.csv").read_text().splitlines()))
        assert [int(r["frame_index"]) for r in frames] == [int(i) for i in indices]
        assert (folder / "diagnostics.png").stat().st_size > 0
    strategy_state, progress = load_run_state(tmp_path / "state")
    assert progress.completed_scenes == ["00_env0_toy_00", "01_env1_toy_01"]
    assert strategy_state["seen_environments"] == ["env0", "env1"]
    assert len(strategy_state["buffer"]["entries"]) == 2 * 4  # every adapted online triplet


class _Killed(BaseException):
    """A kill injected at a write boundary of a scene's end."""


@pytest.fixture(scope="module")
def uninterrupted_heldout_run(tmp_path_factory) -> Path:
    """The run folder of `_config_with_heldout_depth`'s run without a stop (read only)."""
    run_dir = tmp_path_factory.mktemp("uninterrupted")
    run_adaptation(_config_with_heldout_depth(), run_dir)
    return run_dir


#: the tests that compare with the uninterrupted run share one worker, so it runs once
SHARES_THE_UNINTERRUPTED_RUN = pytest.mark.xdist_group("test_adapt_run_uninterrupted")


@SHARES_THE_UNINTERRUPTED_RUN
def test_killed_run_resumes_with_the_same_final_state(
    tmp_path: Path, monkeypatch, uninterrupted_heldout_run
):
    import continual_slam.deploy.stream as stream

    uninterrupted = uninterrupted_heldout_run
    save = stream.save_run_state

    def killed_after_the_first_scene(state_dir, strategy_state, progress):
        save(state_dir, strategy_state, progress)
        raise _Killed

    monkeypatch.setattr(stream, "save_run_state", killed_after_the_first_scene)
    interrupted = tmp_path / "interrupted"
    with pytest.raises(_Killed):
        run_adaptation(_config_with_heldout_depth(), interrupted)
    monkeypatch.undo()
    first_call = json.loads((interrupted / "summary.json").read_text())  # the killed call's
    resumed_summary = run_adaptation(_config_with_heldout_depth(), interrupted)
    summary = json.loads(resumed_summary.read_text())
    assert len(summary["scenes"]) == 2
    # the run's time counts the killed call's (up to its last summary) and the resumed one's
    assert first_call["compute_seconds"] == first_call["wall_seconds"] > 0
    assert summary["compute_seconds"] == pytest.approx(
        first_call["compute_seconds"] + summary["wall_seconds"]
    )
    # and each call's span: the killed one's as it last wrote it, then the resumed one's
    assert len(first_call["calls"]) == 1 and summary["calls"][0] == first_call["calls"][0]
    assert summary["calls"][1]["seconds"] == summary["wall_seconds"]
    assert summary["calls"][0]["ended_unix"] < summary["calls"][1]["ended_unix"]
    full_state, _ = load_run_state(uninterrupted / "state")
    resumed_state, progress = load_run_state(interrupted / "state")
    assert progress.completed_scenes == ["00_env0_toy_00", "01_env1_toy_01"]
    for key, value in full_state["learners"]["network"]["weights"].items():
        assert torch.equal(value, resumed_state["learners"]["network"]["weights"][key]), key
    assert (uninterrupted / "scenes/01_env1_toy_01/trajectory.txt").read_text() == (
        interrupted / "scenes/01_env1_toy_01/trajectory.txt"
    ).read_text()
    # outputs.figures=false (these runs): no PNG figure, the files they are drawn from all there
    assert not list(uninterrupted.rglob("*.png"))
    assert (uninterrupted / "scenes/01_env1_toy_01/frames.csv").is_file()


def _without_timings(summary: dict) -> dict:
    """summary.json's scenes and depth-forgetting rows without the measured times."""

    def untimed(row: dict) -> dict:
        return {k: v for k, v in row.items() if "seconds" not in k}

    forgetting = summary.get("depth_forgetting") or {}
    return {
        "scenes": [untimed(row) for row in summary["scenes"]],
        "depth_forgetting": [untimed(row) for row in forgetting.get("rows", [])],
    }


def _run_files(run_dir: Path) -> dict[str, object]:
    """Every file a run wrote, by relative path: JSON and CSV without measured times, others
    as bytes (the lock file, logs and temporary files left out)."""
    files = {}
    for path in sorted(run_dir.rglob("*")):
        name = str(path.relative_to(run_dir))
        if not path.is_file() or path.name in (".lock", "train.log") or path.suffix == ".tmp":
            continue
        if path.suffix == ".json":
            content = json.loads(path.read_text())
            if name == "summary.json":
                content = _without_timings(content)
            elif isinstance(content, dict):
                content = {k: v for k, v in content.items() if "seconds" not in k}
            files[name] = content
        elif path.suffix == ".csv":
            rows = list(csv.reader(path.read_text().splitlines()))
            kept = [i for i, column in enumerate(rows[0]) if "seconds" not in column]
            files[name] = [[row[i] for i in kept] for row in rows]
        else:
            files[name] = path.read_bytes()
    return files


def _config_with_heldout_depth():
    cfg = _config(TWO_SCENES + ["strategy=general"])
    with open_dict(cfg):  # held-out depth: its rows resume from summary.json
        cfg.stream.heldout_scenes = [
            {**cfg.dataset, "num_frames": 3, "environment": "env0", "seed": 900}
        ]
    return cfg


@SHARES_THE_UNINTERRUPTED_RUN
@pytest.mark.parametrize("kill", ["before_state_save", "before_progress_file", "after_both"])
def test_a_kill_around_the_last_state_save_resumes_to_the_uninterrupted_files(
    tmp_path: Path, monkeypatch, kill, uninterrupted_heldout_run
):
    """Killed before the last scene's strategy.pt (the scene runs again), between it and
    progress.json, or after both, the resumed run's files equal the uninterrupted run's
    (times aside); the slow test below kills before every write of the scene's end."""
    import continual_slam.run_state as run_state

    save_state, save_progress = run_state.atomic_torch_save, run_state.save_progress_file

    def state_file(path, obj):
        if kill == "before_state_save" and len(obj["progress"]["completed_scenes"]) == 2:
            raise _Killed
        save_state(path, obj)

    def progress_file(state_dir, progress):
        if len(progress.completed_scenes) == 2 and kill != "before_state_save":
            if kill == "before_progress_file":
                raise _Killed
            save_progress(state_dir, progress)
            raise _Killed
        save_progress(state_dir, progress)

    monkeypatch.setattr(run_state, "atomic_torch_save", state_file)
    monkeypatch.setattr(run_state, "save_progress_file", progress_file)
    run_dir = tmp_path / "killed"
    with pytest.raises(_Killed):
        run_adaptation(_config_with_heldout_depth(), run_dir)
    monkeypatch.undo()
    run_adaptation(_config_with_heldout_depth(), run_dir)
    assert _run_files(run_dir) == _run_files(uninterrupted_heldout_run)
    resumed = json.loads((run_dir / "summary.json").read_text())
    assert len(resumed["depth_forgetting"]["rows"]) == 3  # start and each scene, once


@pytest.mark.slow
def test_a_kill_at_every_write_of_a_scene_end_resumes_to_the_uninterrupted_files(
    tmp_path: Path, monkeypatch
):
    """Killed before each file that the last scene's end writes (each write is a rename of a
    finished temporary file: `os.replace` is the boundary), the resumed run's files equal the
    uninterrupted run's, summary.json and the state included (times aside)."""
    import os

    config = _config_with_heldout_depth

    replace = os.replace
    written: list[str] = []

    def recording(source, target, *args, **kwargs):
        if str(target).startswith(str(full)):
            written.append(str(target))
        return replace(source, target, *args, **kwargs)

    full = tmp_path / "full"
    monkeypatch.setattr(os, "replace", recording)
    run_adaptation(config(), full)
    monkeypatch.undo()
    last_scene = str(full / "scenes" / "01_env1_toy_01")
    first = next(i for i, target in enumerate(written) if target.startswith(last_scene))
    boundaries = [Path(target).relative_to(full) for target in written[first:]]
    assert Path("summary.json") in boundaries and Path("state/strategy.pt") in boundaries
    expected = _run_files(full)

    for kill_at, target in enumerate(boundaries, start=first):
        run_dir = tmp_path / f"killed_before_{kill_at}"
        count = iter(range(10**6))

        def killed(source, destination, *args, kill_at=kill_at, run_dir=run_dir, count=count):
            if str(destination).startswith(str(run_dir)) and next(count) == kill_at:
                raise _Killed
            return replace(source, destination, *args)

        monkeypatch.setattr(os, "replace", killed)
        with pytest.raises(_Killed):
            run_adaptation(config(), run_dir)
        monkeypatch.undo()
        run_adaptation(config(), run_dir)
        assert _run_files(run_dir) == expected, f"killed before writing {target}"


def test_temporary_files_of_interrupted_writes_are_removed_when_the_folder_is_opened_again(
    tmp_path: Path,
):
    cfg = _config(TWO_SCENES + ["strategy=fixed"], scene_seeds=(0,))
    run_adaptation(cfg, tmp_path)
    stale = [
        tmp_path / "state" / ".strategy.pt.k3j_x9q2.tmp",  # a kill during the state save
        tmp_path / "scenes" / "00_env0_toy_00" / ".metrics.json.ab12cd34.tmp",
    ]
    kept = tmp_path / "state" / "notes.tmp"  # not one of atomic_write_bytes' names
    for path in [*stale, kept]:
        path.write_bytes(b"partial")
    before = (tmp_path / "state" / "strategy.pt").read_bytes()
    run_adaptation(cfg, tmp_path)  # resumes a finished run: nothing to do but open it
    assert not any(path.exists() for path in stale) and kept.exists()
    assert (tmp_path / "state" / "strategy.pt").read_bytes() == before


def test_resuming_with_a_different_stream_is_refused(tmp_path: Path):
    run_adaptation(_config(TWO_SCENES + ["strategy=fixed"], scene_seeds=(0,)), tmp_path)
    with pytest.raises(ValueError, match=r"other settings: stream\.scenes\.0\.environment"):
        run_adaptation(_config(TWO_SCENES + ["strategy=fixed"], scene_seeds=(5,)), tmp_path)
    # forced, the stream's own check still refuses another scene at a finished position
    with pytest.raises(ValueError, match="use a new run folder"):
        run_adaptation(
            _config(TWO_SCENES + ["strategy=fixed", "resume=force"], scene_seeds=(5,)), tmp_path
        )


def test_the_summarys_wall_time_counts_the_preparation_in(tmp_path: Path, monkeypatch):
    """summary.json's wall_seconds is the whole call's, pre-training (built with the
    deployment) included, not only the scenes'."""
    import continual_slam.deploy.adapt as adapt

    prepare = adapt.deployment_from_config

    def slow_preparation(cfg, output_dir):
        time.sleep(1.0)
        return prepare(cfg, output_dir)

    monkeypatch.setattr(adapt, "deployment_from_config", slow_preparation)
    summary = json.loads(
        run_adaptation(_config(TWO_SCENES + ["strategy=expert"]), tmp_path).read_text()
    )
    scenes_s = sum(row["wall_seconds"] for row in summary["scenes"])
    assert summary["wall_seconds"] >= scenes_s + 1.0


@pytest.mark.parametrize(
    "override, message",
    [
        ("adaptation.update_cycles=0", "update_cycles must be at least 1"),
        ("adaptation.min_distance_m=-1", "min_distance_m must be non-negative"),
        ("buffer.capacity=0", "buffer.capacity is 0"),
        ("strategy._target_=builtins.dict", "not a registered strategy"),
        ("adaptation.checkpoint_every_frames=-1", "checkpoint_every_frames must be at least 0"),
        ("adaptation.max_speed_mps=0", "max_speed_mps must be positive"),
        ("adaptation.max_consecutive_faults=0", "max_consecutive_faults must be at least 1"),
        ("adaptation.loss_scales=[4]", "loss_scales must list distinct scales of 0..3"),
        ("adaptation.loss_scales=[0,0]", "loss_scales must list distinct scales"),
        ("adaptation.asynchronous.max_lag_frames=0", "max_lag_frames must be at least 1"),
        ("trainer.strategy=ddp", "adapts one stream in one process"),
        ("trainer.devices=2", "adapts one stream in one process"),
    ],
)
def test_impossible_configs_are_refused_before_any_work(tmp_path: Path, override, message):
    cfg = _config(TWO_SCENES + ["strategy=dual", "buffer=reservoir", override])
    with pytest.raises(ValueError, match=message):
        run_adaptation(cfg, tmp_path)
    assert not (tmp_path / "scenes").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("adaptation.automask=maybe", r"adaptation.automask"),
        ("adaptation.update_cycles=abc", r"adaptation.update_cycles"),
        ("adaptation.cycles=3", r"adaptation.cycles"),
    ],
)
def test_wrongly_typed_or_unknown_adaptation_options_fail_when_composed(override, message):
    with pytest.raises(Exception, match=message):
        compose_config("train", TWO_SCENES + [override])


def test_an_unregistered_scene_class_is_refused_naming_the_datasets(tmp_path: Path):
    cfg = _config(TWO_SCENES + ["strategy=fixed"])
    with open_dict(cfg):
        cfg.stream.scenes[1]._target_ = "collections.OrderedDict"
    with pytest.raises(ValueError, match=r"stream.scenes\[1\].*not a registered dataset.*kitti"):
        run_adaptation(cfg, tmp_path)
    assert not (tmp_path / "scenes").exists()


def test_the_asynchronous_mode_reports_its_lag_in_metrics_json(tmp_path: Path):
    cfg = _config(
        TWO_SCENES
        + [
            "strategy=dual",
            "adaptation.asynchronous.enabled=true",
            "adaptation.asynchronous.max_lag_frames=2",
            "adaptation.asynchronous.realtime=false",
        ]
    )
    run_adaptation(cfg, tmp_path)
    for folder in sorted((tmp_path / "scenes").iterdir()):
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["asynchronous"] is True and metrics["max_lag_frames"] == 2
        assert 1 <= metrics["pose_lag_frames_max"] <= 2
        triplets = metrics["frames_used"] - 2
        assert metrics["frames_adapted"] + metrics["frames_not_adapted"] == triplets
        assert metrics["frames_adapted"] >= triplets // 2
        # losses arrive late from the worker, and only for the frames it adapted on
        frames = list(csv.DictReader((folder / "frames.csv").read_text().splitlines()))
        assert len(frames) == metrics["frames_total"]
        for column in ("expert_loss_last_cycle", "generalizer_loss_first_cycle", "median_depth_m"):
            assert sum(r[column] != "" for r in frames) == metrics["frames_adapted"], column
        assert all(r["step_translation_m"] != "" for r in frames[1:])


def test_loss_scales_restrict_the_online_loss_only(tmp_path: Path):
    cfg = _config(TWO_SCENES + ["strategy=fixed", "adaptation.loss_scales=[0]"])
    assert build_adaptation_loss(cfg).scales == [0]
    assert build_adaptation_loss(_config(TWO_SCENES)).scales == [0, 1, 2, 3]


@pytest.mark.parametrize(
    ("setting", "expected"), [("null", True), ("true", True), ("false", False)]
)
def test_adaptation_automask_overrides_the_loss_for_the_online_updates_only(setting, expected):
    cfg = _config(TWO_SCENES + [f"adaptation.automask={setting}", "loss.automask=true"])
    assert build_adaptation_loss(cfg).automask is expected
    assert cfg.loss.automask is True  # pre-training (and its cache digest) keep loss.automask


def test_the_fast_path_options_are_settable_from_train_py(tmp_path: Path):
    def reuses(overrides):
        return FastPathOptions.from_adaptation(adaptation_options(_config(TWO_SCENES + overrides)))

    assert reuses([]) == FastPathOptions()
    assert reuses(["adaptation.fast_path=false"]) == FastPathOptions.naive()
    chosen = reuses(["adaptation.split_replay=true", "adaptation.channels_last=true"])
    assert chosen == FastPathOptions(split_replay=True, channels_last=True)
    naive = _config(TWO_SCENES + ["adaptation.fast_path=false", "adaptation.channels_last=true"])
    with pytest.raises(ValueError, match="need adaptation.fast_path=true"):
        run_adaptation(naive, tmp_path)


def test_a_one_off_run_warns_of_random_weights_names_its_folder_and_can_drop_its_state(
    tmp_path: Path, caplog, capsys
):
    cfg = _config(TWO_SCENES + ["strategy=expert", "outputs.keep_state=false"], scene_seeds=(0,))
    with caplog.at_level("WARNING", logger="continual_slam"):
        run_adaptation(cfg, tmp_path)
    warnings = [r.message for r in caplog.records if "start from random weights" in r.message]
    assert len(warnings) == 1 and "model.weights.path" in warnings[0]
    assert (
        capsys.readouterr()
        .out.rstrip()
        .splitlines()[-1]
        .startswith(f"run folder: {tmp_path.resolve()}")
    )
    assert not (tmp_path / "state").exists() and (tmp_path / "summary.json").is_file()
