"""The protocol runner on tiny toy scenes, two replicates: runs, shared prefixes, numbers,
outputs, statistics, logging."""

from __future__ import annotations

import contextlib
import copy
import json
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from lightning.pytorch.loggers import WandbLogger
from omegaconf import open_dict
from tests.testing.configs import compose_config

from continual_slam.deploy import protocol as runner
from continual_slam.deploy.pretraining import pretraining_time
from continual_slam.deploy.protocol import run_protocol
from continual_slam.evaluation.continual_metrics import continual_scores
from continual_slam.evaluation.depth_forgetting import backward_transfer, forward_transfer
from continual_slam.evaluation.kitti_metric import kitti_errors
from continual_slam.evaluation.protocol.plan import (
    plan_runs,
    protocol_streams,
    states_no_longer_needed,
)
from continual_slam.evaluation.protocol.replicates import replicates
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.run_state import load_run_state

# one pytest-xdist worker runs the whole module: its module fixture runs a protocol (1-2 min)
pytestmark = pytest.mark.xdist_group("test_protocol_runner")

TINY = [
    "logger=none",
    "dataset=toy",
    "stream=single",
    "dataset.num_frames=4",  # two adapted triplets per scene
    "dataset.height=32",
    "dataset.width=64",
    "adaptation.update_cycles=1",
    "pretraining.steps=2",
    "pretraining.batch_size=2",
    "trainer.enable_progress_bar=false",
    "outputs.figures=false",  # per-run figures (tests/cli/test_adapt_run.py), not the protocol's
]
STRATEGIES = ["dual", "fixed"]
LENGTHS_M = [1.0, 2.0]
HELDOUT_ENVIRONMENTS = ["pre", "A", "B"]


def _config(tmp_path: Path):
    cfg = compose_config("train", [*TINY, f"pretraining.cache_dir={tmp_path / 'cache'}"])
    with open_dict(cfg):
        toy = dict(cfg.dataset)
        cfg.stream.pretraining_scenes = [{**toy, "num_frames": 6, "environment": "pre"}]
        # depth forgetting: three frames of another instance of each environment
        cfg.stream.heldout_scenes = [
            {**toy, "num_frames": 3, "environment": environment, "seed": 900 + i}
            for i, environment in enumerate(HELDOUT_ENVIRONMENTS)
        ]
        cfg.pretraining.min_distance_m = 0.0
        cfg.protocol = {
            "pretraining": "c",
            "scenes": {"a": {**toy, "environment": "A", "seed": 1}, "b": {**toy, "seed": 2}},
            "adaptation_scenes": ["a", "b"],
            "retention_sequence": ["a", "b", "a"],
            "strategies": STRATEGIES,
            "segment_lengths_m": LENGTHS_M,
            "retention_figure": {"stream": ["a", "b", "a"], "frames": 3},
            "ablation": {
                "strategy": "dual",
                "update_cycles": [1, 2],
                "adaptive_thresholds": [0.5],  # at most adaptation.update_cycles = 1 here
                "streams": [["a"]],
                "replicates": 1,
            },
            "replicates": 2,
            "replicate_scenes": [{"a": {"seed": 1}, "b": {"seed": 2}}, {"a": {"seed": 3}, "b": {}}],
            "reference_strategy": "dual",
        }
        cfg.protocol.scenes.b.environment = "B"
    return cfg


@contextlib.contextmanager
def one_thread():
    """One intra-op thread while the block runs (the pre-training's cache key holds the count:
    a call at another one would pre-train again)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def protocol_run(tmp_path_factory):
    """(config, protocol.json's path, its content, the W&B logger mock, the environments that
    the saved states of dual's c = 1 runs have seen, by run: read here, as a test prunes them)."""
    tmp_path = tmp_path_factory.mktemp("protocol")
    cfg = _config(tmp_path)
    strategy_cfgs = {
        s: compose_config("train", [*TINY, f"strategy={s}"]).strategy for s in STRATEGIES
    }
    wandb = mock.create_autospec(WandbLogger, instance=True)
    # one intra-op thread, as the protocol runs (docs/protocol.md): at 32x64 a second one only
    # waits, and with the other core busy (pytest -n 2) a DepthNet forward of three images took
    # 1.4 s with two threads and 0.03 s with one
    with one_thread(), mock.patch.object(runner, "build_loggers", return_value=[wandb]):
        path = run_protocol(cfg, tmp_path / "run", strategy_cfgs)
    folder = path.parent / "replicate_0" / "runs" / "dual_c1"
    seen = {
        name: load_run_state(folder / name / "state")[0]["seen_environments"]
        for name in ("a-b-a", "b-a", "a-a")
    }
    content = json.loads(path.read_text())
    # the file is what its type writes: it reads back through ProtocolResult unchanged
    assert ProtocolResult.read(path).to_dict() == content
    return cfg, path, content, wandb, seen


def test_each_strategy_runs_the_prefix_tree_once_and_continues_from_saved_state(protocol_run):
    _, path, result, _, seen = protocol_run
    for replicate in (0, 1):
        folder = path.parent / f"replicate_{replicate}" / "runs"
        for strategy in STRATEGIES:
            plan = [
                (r["start"], r["scenes"], r["init_state"])
                for r in result["runs"]
                if r["strategy"] == strategy
                and r["update_cycles"] == 1
                and r["adaptive_threshold"] is None
                and r["replicate"] == replicate
            ]
            assert plan == [
                (["c"], ["a"], None),
                (["c"], ["b", "a"], None),
                (["c", "a"], ["b", "a"], str(folder / f"{strategy}_c1" / "a" / "state")),
                (["c", "a"], ["a"], str(folder / f"{strategy}_c1" / "a" / "state")),
            ]
    # the ablation (replicate 0 only): its c = 1 run is the protocol's own c -> a; only c = 2
    # and the adaptive row run again
    extra = [(r["replicate"], r["strategy"], r["update_cycles"]) for r in result["runs"]]
    assert extra[8:10] == [(0, "dual", 2), (0, "dual", 1)] and len(extra) == 2 * 8 + 2
    assert result["runs"][9]["adaptive_threshold"] == 0.5
    assert result["runs"][9]["run_dir"].endswith("dual_c1_adaptive0.5/a")
    assert result["ablation"]["replicates"] == [0]
    # continued runs carry the parent's state: environments in deployment order
    assert seen == {"a-b-a": ["pre", "A", "B"], "b-a": ["pre", "B", "A"], "a-a": ["pre", "A"]}
    assert (path.parent / "pretrain" / "weights.pt").is_file()
    assert result["pretrained_weights"] == str(path.parent / "pretrain" / "weights.pt")


def test_every_stream_is_measured_on_its_last_scene_with_the_protocol_lengths(protocol_run):
    cfg, path, result, _, _ = protocol_run
    errors = result["replicates"][0]["errors"]["dual"]
    assert set(errors) == {
        "c -> a",
        "c -> b",
        "c -> a -> b",
        "c -> b -> a",
        "c -> a -> b -> a",
        "c -> a -> a",
    }
    run_dir = path.parent / "replicate_0" / "runs" / "dual_c1"
    assert errors["c -> a -> b -> a"]["scene_dir"] == str(run_dir / "a-b-a/scenes/01_A_toy_01")
    assert errors["c -> b -> a"]["scene_dir"] == str(run_dir / "b-a/scenes/01_A_toy_01")
    second = result["replicates"][1]["errors"]["dual"]
    for replicate, measured in ((0, errors), (1, second)):
        for stream in ("c -> a -> b -> a", "c -> a -> a"):
            scene = instantiate(replicates(cfg)[replicate].scene_cfgs["a"])
            scene_dir = Path(measured[stream]["scene_dir"])
            used = np.loadtxt(scene_dir / "frame_indices.txt", dtype=int)
            gt = scene.ground_truth_T_world_cam[used]
            expected = kitti_errors(
                gt, read_kitti_poses(scene_dir / "trajectory.txt"), segment_lengths_m=LENGTHS_M
            )
            assert expected.t_err_percent is not None
            assert measured[stream]["t_err_percent"] == pytest.approx(expected.t_err_percent)
            assert measured[stream]["r_err_deg_per_100m"] == pytest.approx(
                expected.r_err_deg_per_100m
            )
    # replicate 1 deploys another instance of `a` (toy seed 3) with the seed + 1
    assert second["c -> a"]["t_err_percent"] != errors["c -> a"]["t_err_percent"]
    assert [r["seed"] for r in result["replicates"]] == [cfg.seed, cfg.seed + 1]
    assert result["replicates"][1]["scenes"]["a"]["changed"] == {"seed": 3}
    assert result["replicates_vary"] == "scenes and seed"
    # a strategy that never adapts gives the same odometry on `a` whatever came before
    fixed = result["replicates"][0]["errors"]["fixed"]
    assert fixed["c -> b -> a"]["t_err_percent"] == pytest.approx(fixed["c -> a"]["t_err_percent"])
    assert result["non_adapting_strategies"] == ["fixed"]


def test_aq_and_rq_are_the_continual_scores_of_the_stored_errors(protocol_run):
    _, _, result, _, _ = protocol_run
    aq_streams = [tuple(s) for s in result["aq_streams"]]
    rq_pairs = [(tuple(s), tuple(r)) for s, r in result["rq_pairs"]]
    assert rq_pairs == [(("c", "a", "b", "a"), ("c", "a", "a"))]
    for strategy in STRATEGIES:
        per_replicate = []
        for replicate in result["replicates"]:
            stored = {tuple(k.split(" -> ")): v for k, v in replicate["errors"][strategy].items()}
            errors = {k: (v["t_err_percent"], v["r_err_deg_per_100m"]) for k, v in stored.items()}
            expected = continual_scores(errors, aq_streams, rq_pairs)
            assert replicate["scores"][strategy] == pytest.approx(expected)
            per_replicate.append(expected)
        summary = result["summary"]["scores"][strategy]["aq_trans"]
        values = [s["aq_trans"] for s in per_replicate]
        assert summary["values"] == pytest.approx(values)
        assert summary["mean"] == pytest.approx(np.mean(values))
        assert summary["std"] == pytest.approx(np.std(values, ddof=1))
        low, high = summary["ci95"]
        assert (low + high) / 2 == pytest.approx(summary["mean"])
    paired = result["summary"]["paired_differences"]["fixed"]["aq_rot"]
    dual = result["summary"]["scores"]["dual"]["aq_rot"]["values"]
    fixed = result["summary"]["scores"]["fixed"]["aq_rot"]["values"]
    assert paired["differences"] == pytest.approx([d - f for d, f in zip(dual, fixed, strict=True)])
    assert paired["reference_better"] == sum(d > f for d, f in zip(dual, fixed, strict=True))


def test_depth_forgetting_of_the_longest_stream_is_assembled_from_its_chain_of_runs(protocol_run):
    _, path, result, _, _ = protocol_run
    section = result["depth_forgetting"]
    assert section["stream"] == ["c", "a", "b", "a"]  # the longest stream, c -> a -> b -> a
    assert section["rows"] == ["start", "a", "b", "a"]
    assert section["environments"] == HELDOUT_ENVIRONMENTS and section["replicates"] == [0, 1]
    assert list(section["strategies"]) == STRATEGIES
    for strategy in STRATEGIES:
        entry = section["strategies"][strategy]
        for replicate in (0, 1):
            folder = path.parent / f"replicate_{replicate}" / "runs" / f"{strategy}_c1"
            assert entry["runs"][replicate] == [str(folder / "a"), str(folder / "a-b-a")]
            assert entry["row_environments"][replicate] == [["pre"], ["A"], ["B"], ["A"]]
            first, second = (
                json.loads((folder / name / "summary.json").read_text())["depth_forgetting"]
                for name in ("a", "a-b-a")
            )
            for learner, errors in entry["learners"].items():
                own = [first, second]
                matrix = np.array(errors["abs_rel"]["matrices"][replicate], dtype=float)
                assert matrix.shape == (1 + 3, len(HELDOUT_ENVIRONMENTS))  # start + 3 scenes
                parts = [np.array(s["learners"][learner]["abs_rel"]["matrix"]) for s in own]
                # the continued run's start row scores the parent's final networks
                np.testing.assert_allclose(parts[1][0], parts[0][-1], rtol=1e-4)
                np.testing.assert_allclose(matrix, np.vstack([parts[0], parts[1][1:]]))
                trained = entry["row_environments"][replicate]
                for error in ("abs_rel", "a1"):
                    values = np.array(errors[error]["matrices"][replicate], dtype=float)
                    bwt = backward_transfer(values, HELDOUT_ENVIRONMENTS, trained)
                    fwt = forward_transfer(values, HELDOUT_ENVIRONMENTS, trained)
                    assert errors[error]["bwt"]["values"][replicate] == pytest.approx(bwt)
                    assert errors[error]["fwt"]["values"][replicate] == pytest.approx(fwt)
        assert entry["kept_learner"] == ("generalizer" if strategy == "dual" else "network")
    dual = section["strategies"]["dual"]["learners"]["generalizer"]["abs_rel"]["bwt"]
    assert dual["n"] == 2 and dual["mean"] == pytest.approx(np.mean(dual["values"]))
    assert dual["std"] == pytest.approx(np.std(dual["values"], ddof=1))
    # fixed never changes its networks: no transfer
    fixed = section["strategies"]["fixed"]["learners"]["network"]["abs_rel"]
    assert fixed["bwt"]["values"] == pytest.approx([0.0, 0.0], abs=1e-6)


def test_tables_figures_and_the_ablation_are_written_and_logged(protocol_run):
    _, path, result, wandb, _ = protocol_run
    folder = path.parent
    for name in ("errors", "aq", "rq", "differences", "update_cycles"):
        markdown = (folder / "tables" / f"{name}.md").read_text()
        assert "KITTI segment lengths used: 1, 2 m" in markdown
        assert (folder / "tables" / f"{name}.csv").is_file()
    forgetting = (folder / "tables" / "depth_forgetting.md").read_text()
    assert "| dual | generalizer |" in forgetting and "| fixed | network |" in forgetting
    assert (folder / "tables" / "depth_forgetting.csv").is_file()
    matrix = (folder / "tables" / "depth_matrix.md").read_text()
    assert "| dual | generalizer | start |" in matrix and "| fixed | network | start |" in matrix
    aq = (folder / "tables" / "aq.md").read_text()
    assert aq.count("**") >= 2  # a best value is marked
    assert " ± " in aq and "AQ_trans 95 % CI" in aq and "2 runs (replicates)" in aq
    csv_rows = (folder / "tables" / "errors.csv").read_text().splitlines()
    assert csv_rows[0].startswith("Replicate,") and len(csv_rows) == 1 + 2 * 6
    assert "| fixed | AQ_trans |" in (folder / "tables" / "differences.md").read_text()
    assert len(result["git"]["commit"]) == 40 or result["git"]["commit"] == "unknown"
    assert result["config"]["protocol"]["replicates"] == 2
    assert all(
        "heading_change_deg" in scene
        for replicate in result["replicates"]
        for scene in replicate["scenes"].values()
    )
    rows = result["ablation"]["rows"]
    assert [row["update_cycles"] for row in rows] == [1, 2, 1] and rows[0]["relative_fps"] == [1.0]
    assert [row["adaptive_threshold"] for row in rows] == [None, None, 0.5]
    assert [row["update_steps_mean"] for row in rows] == [[1.0], [2.0], [1.0]]
    table = (folder / "tables" / "update_cycles.md").read_text()
    assert "| 1 | 1.00 | 1.00 |" in table and "| at most 1, adaptive 0.5 |" in table
    for name in ("retention_trajectory", "retention_error"):
        assert (folder / "figures" / f"{name}.png").stat().st_size > 1000
    for replicate in result["replicates"]:
        figure = replicate["figures"]["relative_step_error_percent"]["dual"]
        assert figure["frames"] and max(figure["frames"]) <= 3
        assert set(replicate["figures"]["trajectory_xz"]) == set(STRATEGIES)
    logged = {c.kwargs["key"]: c.kwargs for c in wandb.log_table.call_args_list}
    assert set(logged) == {
        "protocol/errors",
        "protocol/aq",
        "protocol/rq",
        "protocol/differences",
        "protocol/update_cycles",
        "protocol/depth_forgetting",
        "protocol/depth_matrix",
    }
    assert logged["protocol/aq"]["columns"][:3] == ["Strategy", "AQ_trans", "AQ_trans 95 % CI"]
    assert logged["protocol/aq"]["data"][0][0] == "dual"
    assert "**" not in logged["protocol/aq"]["data"][0][1]
    images = [c.kwargs["images"][0] for c in wandb.log_image.call_args_list]
    assert images == [
        str(folder / "figures" / f"{n}.png") for n in ("retention_trajectory", "retention_error")
    ]
    (metrics,), _ = wandb.log_metrics.call_args
    summary = result["summary"]["scores"]["dual"]["aq_trans"]
    assert metrics["protocol/dual/aq_trans"] == summary["mean"]
    wandb.experiment.finish.assert_called_once()


def test_a_protocol_run_again_in_its_folder_reuses_every_finished_scene_and_prunes_states(
    protocol_run,
):
    cfg, path, result, _, _ = protocol_run
    cfg = copy.deepcopy(cfg)  # the module's tests share the fixture's
    written = {
        p: p.stat().st_mtime_ns
        for p in path.parent.glob("replicate_*/runs/*/*/scenes/*/metrics.json")
    }
    assert len(written) == 2 * (2 * 6) + 2
    strategy_cfgs = {
        s: compose_config("train", [*TINY, f"strategy={s}"]).strategy for s in STRATEGIES
    }
    states = sorted(path.parent.glob("replicate_*/runs/*/*/state/strategy.pt"))
    assert len(states) == 2 * 2 * 4 + 2
    # a finished run is only read: nothing is built or deployed again; with prune_states every
    # state goes, as no run is left to continue from one, and the runs still count as finished
    with open_dict(cfg):
        cfg.protocol.prune_states = True
    # the whole run's time, from its files (the module's other tests add runs to the folder)
    compute_before = pretraining_time(path.parent).seconds + sum(
        json.loads((Path(r["run_dir"]) / "summary.json").read_text())["compute_seconds"]
        for r in result["runs"]
    )
    with (
        one_thread(),
        mock.patch.object(runner, "run_adaptation", side_effect=AssertionError("deployed")),
    ):
        again = json.loads(run_protocol(cfg, path.parent, strategy_cfgs).read_text())
    assert {p: p.stat().st_mtime_ns for p in written} == written
    assert [r["errors"] for r in again["replicates"]] == [r["errors"] for r in result["replicates"]]
    assert again["summary"] == result["summary"]
    # the whole run's time is the first call's work, read back from the run folders: the
    # second call, which only read them, adds nothing but its own wall time beside it
    assert again["compute_seconds"] == pytest.approx(compute_before)
    assert again["wall_seconds"] < again["compute_seconds"]
    assert 0 < result["pretraining_seconds"] < result["compute_seconds"]
    # elapsed: the first call held all the work, so its span; the second call adds its own
    # span and nothing else (its spans do not overlap the first call's work)
    assert result["elapsed_seconds"] == pytest.approx(result["wall_seconds"], abs=0.05)
    assert again["wall_seconds"] + result["pretraining_seconds"] < again["elapsed_seconds"]
    assert again["elapsed_seconds"] <= result["elapsed_seconds"] + again["wall_seconds"] + 0.05
    assert not any(state.exists() for state in states)
    assert all((state.parent / "progress.json").is_file() for state in states)
    # a stream added later that continues from a pruned state is refused, naming the file
    with open_dict(cfg):
        cfg.protocol.ablation.streams = [["a"], ["a", "b"], ["a", "a"]]
    with (
        mock.patch.object(runner, "run_adaptation", side_effect=AssertionError("deployed")),
        pytest.raises(FileNotFoundError, match=r"dual_c2/a/state/strategy.pt is missing"),
    ):
        run_protocol(cfg, path.parent, strategy_cfgs)


def test_prune_states_keeps_what_a_later_call_with_other_strategies_continues_from(tmp_path):
    cfg = _config(tmp_path)
    with open_dict(cfg):
        cfg.protocol.strategies = ["fixed"]  # dual runs only as the ablation in this call
    streams = protocol_streams("c", ["a", "b"], ["a", "b", "a"], {"a": "A", "b": "B"})
    # the ablation's own rows: their runs' states go once they are finished
    assert runner._streams_kept_for(cfg, streams, runner.Variant("dual", 2)) == [("c", "a")]
    # dual at the protocol's c: its ablation run c -> a finished, its state stays, as a call
    # that lists dual continues from it (c -> a -> b -> a, c -> a -> a)
    kept_for = plan_runs(runner._streams_kept_for(cfg, streams, runner.Variant("dual", 1)))
    assert ("c", "a") in [run.start for run in kept_for]
    assert states_no_longer_needed(kept_for, {("c", "a")}) == []


def test_unknown_names_are_refused_before_any_run(tmp_path):
    cfg = _config(tmp_path)
    cfg.protocol.retention_sequence = ["a", "x"]
    with pytest.raises(ValueError, match=r"retention_sequence names \['x'\]"):
        run_protocol(cfg, tmp_path / "run", {"dual": None, "fixed": None})
    assert not (tmp_path / "run").exists()


class _Stop(Exception):
    pass


@pytest.mark.parametrize("per_replicate", [False, True])
def test_pretraining_is_shared_unless_each_replicate_pretrains_with_its_seed(
    tmp_path, per_replicate
):
    cfg = _config(tmp_path)
    with open_dict(cfg):
        cfg.protocol.replicate_pretraining = per_replicate
    calls = []

    def pretrain(run_cfg, triplets, output_dir, loggers):
        calls.append((run_cfg.seed, output_dir))
        return output_dir / "pretrain" / "weights.pt"

    def execute(run_cfg, strategy_cfgs, variant, runs, output_dir, weights, scenes, kept_for, *_):
        calls.append(("execute", run_cfg.seed, output_dir, weights))
        raise _Stop

    with (
        mock.patch.object(runner, "build_loggers", return_value=[]),
        mock.patch.object(runner, "build_pretraining_triplets", return_value=(None, "pre")),
        mock.patch.object(runner, "pretrain_weights", side_effect=pretrain),
        mock.patch.object(runner, "_execute", side_effect=execute),
        pytest.raises(_Stop),
    ):
        run_protocol(
            cfg,
            tmp_path / "run",
            {s: compose_config("train", [*TINY, f"strategy={s}"]).strategy for s in STRATEGIES},
        )
    run = tmp_path / "run"
    if per_replicate:
        weights = run / "replicate_0" / "pretrain" / "weights.pt"
        assert calls == [
            (cfg.seed, run / "replicate_0"),
            ("execute", cfg.seed, run / "replicate_0", weights),
        ]
    else:
        weights = run / "pretrain" / "weights.pt"
        assert calls == [(cfg.seed, run), ("execute", cfg.seed, run / "replicate_0", weights)]


def test_only_a_run_whose_saved_progress_has_every_scene_counts_as_finished(protocol_run, tmp_path):
    cfg, path, _, _, _ = protocol_run
    run_dir = tmp_path / "b-a"
    source = path.parent / "replicate_0" / "runs" / "dual_c1" / "b-a"
    (run_dir / "state").mkdir(parents=True)
    for name in ("summary.json", "state/progress.json"):
        (run_dir / name).write_bytes((source / name).read_bytes())
    scenes = [instantiate(cfg.protocol.scenes[name]) for name in ("b", "a")]
    assert runner._finished(run_dir, scenes)
    assert not runner._finished(run_dir, scenes[:1])  # another stream in this folder
    progress = json.loads((run_dir / "state" / "progress.json").read_text())
    (run_dir / "state" / "scene_checkpoint.pt").touch()  # killed inside a later scene
    assert not runner._finished(run_dir, scenes)
    (run_dir / "state" / "scene_checkpoint.pt").unlink()
    progress["completed_scenes"] = progress["completed_scenes"][:1]  # killed after scene 1
    (run_dir / "state" / "progress.json").write_text(json.dumps(progress))
    assert not runner._finished(run_dir, scenes)
