"""The protocol runner: every strategy over every stream AQ and RQ need, then tables and figures.

The protocol runs `protocol.replicates` times (evaluation.protocol.replicates: other scene
instances, seed + r). Within replicate r, per strategy (and update-cycle count of the ablation)
the needed streams form a prefix tree (evaluation.protocol.plan.plan_runs); each run is one call
of run_adaptation in `replicate_<r>/runs/<strategy>_c<c>/<run>/`, the root runs starting fresh
from the pre-trained weights, the others from their parent run's saved state (init_state).
Errors are measured on each stream's last scene with `protocol.segment_lengths_m`; where the
stream config lists held-out scenes, each strategy's depth-forgetting matrix of the longest
stream is assembled from the summary.json of its chain of runs (evaluation.protocol.forgetting).
protocol.json holds every raw number, the git commit and the resolved config; the tables and
figures are drawn from it alone. A stopped protocol resumes: finished scenes are not run again.
With `protocol.prune_states` a run's strategy.pt (its weights, optimisers and buffer) is deleted
as soon as no run is left to continue from it, in this call or in a later one given other
strategies (`_streams_kept_for`); progress.json stays, so the run still counts as finished.
"""

from __future__ import annotations

import copy
import json
import logging
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

from continual_slam.deploy.adapt import run_adaptation
from continual_slam.deploy.build import build_loggers
from continual_slam.deploy.config_schema import pretraining_options, protocol_options
from continual_slam.deploy.pretraining import (
    PretrainingTime,
    build_pretraining_triplets,
    pretrain_weights,
    pretraining_time,
    wants_pretraining,
)
from continual_slam.deploy.run_time import call_span, covered_seconds
from continual_slam.deploy.stream import scene_folder_name
from continual_slam.errors import ConfigError, UserError
from continual_slam.evaluation.continual_metrics import Stream, continual_scores, format_stream
from continual_slam.evaluation.heading import heading_change_deg
from continual_slam.evaluation.protocol import figures, report
from continual_slam.evaluation.protocol.forgetting import assemble_stream, forgetting_section
from continual_slam.evaluation.protocol.measure import (
    load_scene_trajectories,
    relative_step_errors_percent,
    scene_errors,
)
from continual_slam.evaluation.protocol.plan import (
    PlannedRun,
    ProtocolStreams,
    longest_stream,
    plan_runs,
    protocol_streams,
    run_chain,
    states_no_longer_needed,
)
from continual_slam.evaluation.protocol.publish import publish_results
from continual_slam.evaluation.protocol.replicates import (
    Replicate,
    replicate_config,
    replicates,
    summary_record,
    varies,
)
from continual_slam.evaluation.protocol.result import ProtocolResult, ReplicateResult
from continual_slam.evaluation.statistics import paired_difference
from continual_slam.provenance import git_revision
from continual_slam.run_lock import run_folder_lock
from continual_slam.run_state import SCENE_CHECKPOINT_FILE, STATE_FILE, saved_progress

log = logging.getLogger(__name__)


class UnfinishedUnitError(UserError, RuntimeError):
    """A fan-out's merge found a run that its unit did not finish."""


@dataclass(frozen=True)
class Variant:
    """A strategy at one number of update cycles c: exactly c, or at most c with adaptive cycles
    stopping at `adaptive_threshold` (adaptation.adaptive_cycles.min_relative_decrease)."""

    strategy: str
    update_cycles: int
    adaptive_threshold: float | None = None

    @property
    def folder(self) -> str:
        fixed = f"{self.strategy}_c{self.update_cycles}"
        return (
            fixed
            if self.adaptive_threshold is None
            else f"{fixed}_adaptive{self.adaptive_threshold:g}"
        )


def typed_protocol(cfg: DictConfig) -> DictConfig:
    """A copy of `cfg` whose `protocol` node is checked and completed by ProtocolOptions
    (`config_schema.protocol_options`: its defaults filled in, its own checks run)."""
    options = protocol_options(cfg)
    typed = copy.deepcopy(cfg)
    with open_dict(typed):
        typed.protocol = asdict(options)
    return typed


def validate_protocol_config(cfg: DictConfig, strategy_cfgs: Mapping[str, DictConfig]) -> None:
    """Refuse unknown scene or strategy names and impossible values before any run starts
    (`cfg` as `typed_protocol` gives it; ProtocolOptions checks the rest)."""
    protocol = cfg.protocol
    names = set(protocol.scenes)
    if cfg.get("init_state"):
        raise ValueError(
            "init_state is not used by the protocol: its streams start at the "
            "pre-training stage (stream.pretraining_scenes)"
        )
    referenced = {
        "protocol.adaptation_scenes": list(protocol.adaptation_scenes),
        "protocol.retention_sequence": list(protocol.retention_sequence),
        "protocol.retention_figure.stream": list(protocol.retention_figure.stream),
        "protocol.ablation.streams": [n for s in protocol.ablation.streams for n in s],
    }
    for key, used in referenced.items():
        unknown = sorted(set(used) - names)
        if unknown:
            raise ValueError(f"{key} names {unknown}, not in protocol.scenes ({sorted(names)})")
    missing = sorted(set(protocol_strategies(cfg)) - set(strategy_cfgs))
    if missing:
        raise ValueError(f"no strategy config given for {missing}")
    replicates(cfg)  # refuses a replicate_scenes table that does not fit


def run_config(
    cfg: DictConfig,
    strategy_cfg: DictConfig,
    variant: Variant,
    scene_cfgs: list[dict],
    init_state: Path | None,
    weights: Path | None,
) -> DictConfig:
    """The config of one run: the protocol's config with this strategy, c, scenes and start.

    Runs log to their files only (the protocol job logs the results); they never pre-train, the
    protocol did that once; a fresh run still seeds its replay buffer with the pre-training data.
    """
    container = OmegaConf.to_container(cfg, resolve=False)
    container.pop("protocol")
    container["logger"] = None
    container["strategy"] = OmegaConf.to_container(strategy_cfg, resolve=False)
    container["stream"]["scenes"] = scene_cfgs
    container["adaptation"]["update_cycles"] = variant.update_cycles
    if variant.adaptive_threshold is not None:
        container["adaptation"].setdefault("adaptive_cycles", {}).update(
            enabled=True, min_relative_decrease=variant.adaptive_threshold
        )
    container["init_state"] = None if init_state is None else str(init_state)
    container["pretraining"]["run"] = "never"
    if weights is not None:
        container["model"]["weights"] = {"path": str(weights), "format": "native"}
    return OmegaConf.create(container)


def _main_streams(cfg: DictConfig, streams: ProtocolStreams) -> list[Stream]:
    """What every strategy runs at the configured c: Table 2's rows and Fig. 5/6's stream."""
    pretrain = str(cfg.protocol.pretraining)
    main = [stream for stream, _ in streams.table_streams]
    main.append((pretrain, *cfg.protocol.retention_figure.stream))
    return main


def _forgetting_stream(cfg: DictConfig, streams: ProtocolStreams) -> Stream:
    """The stream whose depth-forgetting matrix the protocol reports: the longest main stream,
    the one that deploys every deployment scene in order (c -> k1 -> r1 -> k2 -> r2)."""
    return longest_stream(_main_streams(cfg, streams))


def _ablation_streams(cfg: DictConfig) -> list[Stream]:
    """What each of Table 5's rows runs (protocol.ablation.streams after the pre-training)."""
    pretrain = str(cfg.protocol.pretraining)
    return [(pretrain, *stream) for stream in cfg.protocol.ablation.streams]


def _needed_streams(
    cfg: DictConfig, streams: ProtocolStreams, with_ablation: bool = True
) -> dict[Variant, list[Stream]]:
    """The streams each variant runs: the main streams for every strategy at the configured c,
    the ablation streams for the ablation strategy at each of its c (if `with_ablation`)."""
    main = _main_streams(cfg, streams)
    needed: dict[Variant, list[Stream]] = {}
    for strategy in cfg.protocol.strategies:
        needed[Variant(str(strategy), int(cfg.adaptation.update_cycles))] = list(main)
    for variant in _ablation_variants(cfg) if with_ablation else []:
        needed.setdefault(variant, []).extend(_ablation_streams(cfg))
    return needed


def _streams_kept_for(cfg: DictConfig, streams: ProtocolStreams, variant: Variant) -> list[Stream]:
    """The streams a later call of the protocol in the same folder may run for `variant`,
    whichever strategies and replicates it is given: the main streams at the configured c, the
    ablation's for an ablation variant. protocol.prune_states keeps what they need."""
    kept: list[Stream] = []
    if variant == Variant(variant.strategy, int(cfg.adaptation.update_cycles)):
        kept += _main_streams(cfg, streams)
    if variant in _ablation_variants(cfg):
        kept += _ablation_streams(cfg)
    return kept


def _ablation_variants(cfg: DictConfig) -> list[Variant]:
    """Table 5's rows: the ablation strategy at each c of protocol.ablation.update_cycles, then
    with adaptive cycles (at most adaptation.update_cycles) at each of
    protocol.ablation.adaptive_thresholds."""
    ablation, strategy = cfg.protocol.ablation, str(cfg.protocol.ablation.strategy)
    fixed = [Variant(strategy, int(cycles)) for cycles in ablation.update_cycles]
    most = int(cfg.adaptation.update_cycles)
    thresholds = ablation.adaptive_thresholds
    return fixed + [Variant(strategy, most, float(t)) for t in thresholds]


def _finished(run_dir: Path, scenes: list) -> bool:
    """True when run_dir's saved progress has every one of `scenes` done and nothing is left
    in the middle of a scene, so the run need not be built again to be resumed."""
    progress = saved_progress(run_dir / "state")
    expected = [scene_folder_name(index, scene) for index, scene in enumerate(scenes)]
    return (
        progress is not None
        and progress.completed_scenes == expected
        and (run_dir / "summary.json").is_file()
        and not (run_dir / "state" / SCENE_CHECKPOINT_FILE).exists()
    )


def _check_init_state(init_state: Path | None, run_dir: Path) -> None:
    """Refuse to start run_dir from a parent state that protocol.prune_states deleted."""
    if init_state is None or (run_dir / "state" / STATE_FILE).is_file():
        return  # a fresh start, or the run resumes from its own state
    if not (init_state / STATE_FILE).is_file():
        raise FileNotFoundError(
            f"{init_state / STATE_FILE} is missing, and the run {run_dir} continues from it: "
            "protocol.prune_states deleted it when no run of the protocol was left to continue "
            f"from it. Delete {init_state.parent} to have it run again first"
        )


def _execute(
    cfg: DictConfig,
    strategy_cfgs: Mapping[str, DictConfig],
    variant: Variant,
    runs: list[PlannedRun],
    output_dir: Path,
    weights: Path | None,
    scenes: Mapping[str, object],
    kept_for: list[PlannedRun],
) -> tuple[dict[Stream, Path], list[dict]]:
    """Run the planned runs in order (a finished one is only read); returns each stream's scene
    folder and a run record. scenes: the replicate's scene objects by name. With
    protocol.prune_states, a run's state is deleted once no run of `kept_for` (the variant's
    runs in any call of the protocol) is left to continue from it."""

    def folder(run: PlannedRun) -> Path:
        return _run_folder(output_dir, variant, run)

    def scenes_of(run: PlannedRun) -> list:
        return [scenes[name] for name in run.scenes]

    prune_states = bool(cfg.protocol.prune_states)
    finished = {run.end for run in kept_for if _finished(folder(run), scenes_of(run))}
    kept_run_of = {run.end: run for run in kept_for}
    run_dirs: dict[Stream, Path] = {}
    scene_dirs: dict[Stream, Path] = {}
    records = []
    for run in runs:
        run_dir = folder(run)
        init_state = None if run.is_fresh else run_dirs[run.start] / "state"
        scene_cfgs = [
            OmegaConf.to_container(cfg.protocol.scenes[name], resolve=True) for name in run.scenes
        ]
        run_cfg = run_config(
            cfg, strategy_cfgs[variant.strategy], variant, scene_cfgs, init_state, weights
        )
        log.info(
            "%s: %s (from %s)", variant.folder, format_stream(run.end), format_stream(run.start)
        )
        started = time.perf_counter()
        if _finished(run_dir, scenes_of(run)):
            summary_path = run_dir / "summary.json"
        else:
            _check_init_state(init_state, run_dir)
            summary_path = run_adaptation(run_cfg, run_dir)
        summary = json.loads(summary_path.read_text())
        rows = summary["scenes"]
        for stream, row in zip(run.streams, rows, strict=True):
            scene_dirs[stream] = run_dir / "scenes" / row["scene"]
        run_dirs[run.end] = run_dir
        finished.add(run.end)
        if prune_states:
            for end in states_no_longer_needed(kept_for, finished):
                (folder(kept_run_of[end]) / "state" / STATE_FILE).unlink(missing_ok=True)
        records.append(
            {
                "strategy": variant.strategy,
                "update_cycles": variant.update_cycles,
                "adaptive_threshold": variant.adaptive_threshold,
                "start": list(run.start),
                "scenes": list(run.scenes),
                "init_state": None if init_state is None else str(init_state),
                "run_dir": str(run_dir),
                "wall_seconds": time.perf_counter() - started,
                # every call's time on the run (its summary.json; a run finished at a version
                # before compute_seconds gives its last call's)
                "compute_seconds": summary.get("compute_seconds", summary.get("wall_seconds")),
                # each call's span (None: a call of a version that kept none)
                "calls": summary.get("calls"),
            }
        )
    return scene_dirs, records


def _run_folder(output_dir: Path, variant: Variant, run: PlannedRun) -> Path:
    """Where a replicate (output_dir) keeps one run of a variant."""
    return output_dir / "runs" / variant.folder / run.name


def _stream_forgetting(run_dirs: list[Path], stream: Stream) -> dict | None:
    """The depth-forgetting matrices of `stream` from the summary.json of each run of its
    chain (assemble_stream), or None where a run has none (no stream.heldout_scenes)."""
    sections = [
        json.loads((d / "summary.json").read_text()).get("depth_forgetting") for d in run_dirs
    ]
    if not all(sections):
        return None
    return assemble_stream(sections, [str(d) for d in run_dirs], len(stream) - 1)


def _scores(errors: Mapping[Stream, Mapping], streams: ProtocolStreams) -> dict | None:
    """continual_scores, or None where a needed stream has no t_err / r_err."""
    needed = [*streams.aq_streams, *(s for pair in streams.rq_pairs for s in pair)]
    if any(errors[s]["t_err_percent"] is None for s in needed):
        return None
    pairs = {s: (errors[s]["t_err_percent"], errors[s]["r_err_deg_per_100m"]) for s in needed}
    return continual_scores(pairs, streams.aq_streams, streams.rq_pairs)


def _ablation_rows(cfg: DictConfig, errors: Mapping[Variant, Mapping]) -> list[dict]:
    """Per row of the ablation (_ablation_variants): adapted frames per second over its streams
    (relative to the first row), the mean optimiser steps per learner and frame, the errors."""
    streams = _ablation_streams(cfg)
    rows = []
    for variant in _ablation_variants(cfg):
        measured = errors[variant]
        frames = sum(measured[s]["frames_used"] for s in streams)
        seconds = sum(
            measured[s]["seconds_per_frame"] * measured[s]["frames_used"] for s in streams
        )
        rows.append(
            {
                "update_cycles": variant.update_cycles,
                "adaptive_threshold": variant.adaptive_threshold,
                "frames_per_second": frames / max(seconds, 1e-9),
                "update_steps_mean": _mean_update_steps([measured[s] for s in streams]),
                "errors": {s: measured[s] for s in streams},
            }
        )
    for row in rows:
        row["relative_fps"] = row["frames_per_second"] / rows[0]["frames_per_second"]
    return rows


def _mean_update_steps(measured: list[Mapping]) -> float | None:
    """Optimiser steps per learner and adapted frame over scenes' measured errors (the frames
    of each scene weighted equally per learner); None where a scene did not record them."""
    means = [m.get("update_steps_mean") for m in measured]
    if any(not mean for mean in means):
        return None
    weights = [m["frames_used"] for m in measured]
    per_scene = [float(np.mean(list(mean.values()))) for mean in means]
    return float(np.average(per_scene, weights=weights))


def _figure_numbers(
    cfg: DictConfig, scene, scene_dirs_of: Mapping[str, Mapping[Stream, Path]]
) -> dict:
    """One replicate's numbers of Fig. 5 and 6 over the retention figure stream: bird's-eye
    x / z of every strategy's estimate and the ground truth, and the relative step errors."""
    protocol = cfg.protocol
    stream = (str(protocol.pretraining), *protocol.retention_figure.stream)
    trajectories_xz, step_errors, gt = {}, {}, None
    for strategy, scene_dirs in scene_dirs_of.items():
        trajectories = load_scene_trajectories(scene_dirs[stream], scene)
        pred = trajectories.pred_T_world_cam
        trajectories_xz[strategy] = [pred[:, 0, 3].tolist(), pred[:, 2, 3].tolist()]
        gt = trajectories.gt_T_world_cam
        if gt is not None:
            frames = trajectories.frame_indices[1:]
            keep = frames <= int(protocol.retention_figure.frames)
            errors = relative_step_errors_percent(gt, pred)
            step_errors[strategy] = {
                "frames": frames[keep].tolist(),
                "error_percent": errors[keep].tolist(),
            }
    return {
        "stream": list(stream),
        "ground_truth_xz": None if gt is None else [gt[:, 0, 3].tolist(), gt[:, 2, 3].tolist()],
        "trajectory_xz": trajectories_xz,
        "relative_step_error_percent": step_errors,
    }


def _resolved(cfg: DictConfig) -> dict:
    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except Exception:  # an interpolation only Hydra's job can resolve: keep it unresolved
        return OmegaConf.to_container(cfg, resolve=False)


def _by_stream(measured: Mapping[Stream, dict]) -> dict:
    return {format_stream(stream): values for stream, values in measured.items()}


def _replicate_scenes(cfg: DictConfig, replicate: Replicate) -> tuple[dict, ProtocolStreams]:
    """Replicate r's scene objects by name and the protocol's streams over them."""
    protocol = cfg.protocol
    scenes = {name: instantiate(scene_cfg) for name, scene_cfg in replicate.scene_cfgs.items()}
    streams = protocol_streams(
        str(protocol.pretraining),
        list(protocol.adaptation_scenes),
        list(protocol.retention_sequence),
        {name: str(scene.environment) for name, scene in scenes.items()},
    )
    return scenes, streams


def _unfinished_units(cfg: DictConfig, output_dir: Path) -> dict[tuple[int, str], list[Path]]:
    """The fan-out units, (replicate, strategy), with a run in output_dir that is not finished,
    and those runs' folders."""
    unfinished: dict[tuple[int, str], list[Path]] = {}
    for replicate in replicates(cfg):
        scenes, streams = _replicate_scenes(cfg, replicate)
        rep_cfg = replicate_config(cfg, replicate)
        with_ablation = _with_ablation(cfg, replicate.index)
        for variant, needed in _needed_streams(rep_cfg, streams, with_ablation).items():
            for run in plan_runs(needed):
                folder = _run_folder(output_dir / replicate.folder, variant, run)
                if not _finished(folder, [scenes[name] for name in run.scenes]):
                    unfinished.setdefault((replicate.index, variant.strategy), []).append(folder)
    return unfinished


def _run_replicate(
    cfg: DictConfig,
    replicate: Replicate,
    strategy_cfgs: Mapping[str, DictConfig],
    output_dir: Path,
    shared_weights: Path | None,
    with_ablation: bool,
    only_strategy: str | None = None,
) -> tuple[ReplicateResult | None, list[dict], ProtocolStreams, dict[str, dict | None]]:
    """Every strategy over every needed stream of one replicate in output_dir/replicate_<r>;
    returns its protocol.json entry, its run records, its streams and each strategy's
    depth-forgetting matrices of the longest stream (None without held-out scenes).
    only_strategy: a fan-out's unit, which runs that strategy's variants and returns no entry."""
    protocol = cfg.protocol
    rep_cfg = replicate_config(cfg, replicate)
    rep_dir = output_dir / replicate.folder
    scenes, streams = _replicate_scenes(cfg, replicate)
    environment_of = {name: str(scene.environment) for name, scene in scenes.items()}
    weights = shared_weights
    if protocol.replicate_pretraining and wants_pretraining(rep_cfg):
        triplets, _ = build_pretraining_triplets(rep_cfg)
        weights = pretrain_weights(rep_cfg, triplets, rep_dir, loggers=[])
    lengths_m = [float(length) for length in protocol.segment_lengths_m]
    errors: dict[Variant, dict[Stream, dict]] = {}
    scene_dirs_of: dict[str, dict[Stream, Path]] = {}
    forgetting: dict[str, dict | None] = {}
    longest = _forgetting_stream(rep_cfg, streams)
    records = []
    for variant, needed in _needed_streams(rep_cfg, streams, with_ablation).items():
        if only_strategy is not None and variant.strategy != only_strategy:
            continue
        kept_for = plan_runs(_streams_kept_for(rep_cfg, streams, variant) + needed)
        runs = plan_runs(needed)
        scene_dirs, run_records = _execute(
            rep_cfg, strategy_cfgs, variant, runs, rep_dir, weights, scenes, kept_for
        )
        records += [{"replicate": replicate.index, **record} for record in run_records]
        errors[variant] = {
            stream: scene_errors(folder, scenes[stream[-1]], lengths_m)
            for stream, folder in scene_dirs.items()
        }
        if variant == Variant(variant.strategy, int(cfg.adaptation.update_cycles)):
            scene_dirs_of[variant.strategy] = scene_dirs
            chain = [_run_folder(rep_dir, variant, run) for run in run_chain(runs, longest)]
            forgetting[variant.strategy] = _stream_forgetting(chain, longest)
    if only_strategy is not None:
        return None, records, streams, forgetting
    strategies = [str(s) for s in protocol.strategies]
    main_errors = {s: errors[Variant(s, int(cfg.adaptation.update_cycles))] for s in strategies}
    figure_scene = scenes[str(protocol.retention_figure.stream[-1])]
    entry = ReplicateResult(
        replicate=replicate.index,
        seed=replicate.seed,
        scenes={
            name: {
                "environment": environment_of[name],
                "scene_name": str(scene.scene_name),
                "changed": replicate.overrides.get(name, {}),
                "heading_change_deg": _heading_change(scene),
            }
            for name, scene in scenes.items()
        },
        pretrained_weights=None if weights is None else str(weights),
        errors={s: _by_stream(main_errors[s]) for s in strategies},
        scores={s: _scores(main_errors[s], streams) for s in strategies},
        figures=_figure_numbers(cfg, figure_scene, {s: scene_dirs_of[s] for s in strategies}),
        ablation_rows=(
            [{**row, "errors": _by_stream(row["errors"])} for row in _ablation_rows(cfg, errors)]
            if with_ablation
            else None
        ),
    )
    return entry, records, streams, {s: forgetting[s] for s in strategies}


def _heading_change(scene) -> float | None:
    gt = getattr(scene, "ground_truth_T_world_cam", None)
    return None if gt is None else heading_change_deg(np.asarray(gt))


def _ablation_summary(cfg: DictConfig, entries: list[ReplicateResult]) -> dict:
    """Table 5's rows with one value per replicate that ran the ablation."""
    ran = [entry for entry in entries if entry.ablation_rows is not None]
    streams = [format_stream(stream) for stream in _ablation_streams(cfg)]
    rows = []
    for i, variant in enumerate(_ablation_variants(cfg)):
        per_replicate = [entry.ablation_rows[i] for entry in ran]
        rows.append(
            {
                "update_cycles": variant.update_cycles,
                "adaptive_threshold": variant.adaptive_threshold,
                "relative_fps": [row["relative_fps"] for row in per_replicate],
                "frames_per_second": [row["frames_per_second"] for row in per_replicate],
                "update_steps_mean": [row["update_steps_mean"] for row in per_replicate],
                "errors": {s: [row["errors"][s] for row in per_replicate] for s in streams},
            }
        )
    return {
        "strategy": str(cfg.protocol.ablation.strategy),
        "replicates": [entry.replicate for entry in ran],
        "streams": streams,
        "rows": rows,
    }


def _score_summary(strategies: list[str], reference: str, entries: list[ReplicateResult]) -> dict:
    """Per strategy and score: every replicate's value, mean, std and 95 % interval; the paired
    differences of the reference strategy to each baseline."""
    summary: dict = {"scores": {}, "paired_differences": {}}
    per_strategy = {s: [entry.scores[s] for entry in entries] for s in strategies}
    for strategy, scores in per_strategy.items():
        summary["scores"][strategy] = {}
        for name in report.SCORE_NAMES:
            values = [None if s is None else s[name] for s in scores]
            summary["scores"][strategy][name] = summary_record(values)
    if reference in per_strategy:
        for baseline in per_strategy:
            if baseline == reference:
                continue
            summary["paired_differences"][baseline] = {}
            for name in report.SCORE_NAMES:
                a = summary["scores"][reference][name]["values"]
                b = summary["scores"][baseline][name]["values"]
                paired = paired_difference(a, b, higher_is_better=True)
                summary["paired_differences"][baseline][name] = {
                    "differences": paired.differences,
                    "mean": paired.summary.mean,
                    "ci95": None if paired.summary.ci95 is None else list(paired.summary.ci95),
                    "reference_better": paired.a_better,
                    "n": paired.summary.n,
                }
    return summary


def run_protocol(
    cfg: DictConfig,
    output_dir: Path,
    strategy_cfgs: Mapping[str, DictConfig],
    command: str | None = None,
) -> Path:
    """Run the protocol of `cfg.protocol` into `output_dir`; returns protocol.json's path.

    strategy_cfgs: the `strategy` config node of every strategy named in the protocol;
    command: the command line that started it, recorded in protocol.json (with this call's
    wall time: a resumed protocol counts only the part run by its last call).
    Replicate r runs in output_dir/replicate_<r>/ (see replicates.py); the pre-trained weights
    are shared (output_dir/pretrain/) unless protocol.replicate_pretraining is set. Holds the
    folder's lock throughout (continual_slam.run_lock).
    """
    cfg = typed_protocol(cfg)
    validate_protocol_config(cfg, strategy_cfgs)
    fanout = cfg.protocol.fanout
    if fanout.replicate is not None:  # a unit: each of its runs locks its own run folder
        return _run_unit(cfg, Path(output_dir), strategy_cfgs)
    with run_folder_lock(output_dir):
        return _run_protocol(cfg, Path(output_dir), strategy_cfgs, command, merge=fanout.merge)


def _elapsed_seconds(
    records: list[dict], pretraining: PretrainingTime, call_seconds: float
) -> float | None:
    """The time during which any of the protocol's work ran: every run's calls, the
    pre-trainings and this call (`call_seconds` up to now), overlaps (a fan-out's parallel
    jobs) counted once and the gaps between calls not at all; None where a run or a
    pre-training kept no call times (written by an earlier version)."""
    groups = [pretraining.calls, *(record["calls"] for record in records)]
    if any(group is None for group in groups):
        return None
    spans = [call_span(call) for group in groups for call in group]
    spans.append(call_span({"ended_unix": time.time(), "seconds": call_seconds}))
    return covered_seconds(spans)


def protocol_strategies(cfg: DictConfig) -> list[str]:
    """Every strategy the protocol deploys: protocol.strategies, then the ablation's strategy
    where Table 5 runs and it is not among them."""
    protocol = cfg.protocol
    names = [str(name) for name in protocol.strategies]
    ablates = protocol.ablation.update_cycles or protocol.ablation.adaptive_thresholds
    if ablates and str(protocol.ablation.strategy) not in names:
        names.append(str(protocol.ablation.strategy))
    return names


def _shared_weights(cfg: DictConfig, output_dir: Path) -> Path | None:
    """The pre-trained weights every replicate starts from (output_dir/pretrain), or None where
    each replicate pre-trains its own or there is no pre-training."""
    if cfg.protocol.replicate_pretraining or not wants_pretraining(cfg):
        return None
    triplets, _ = build_pretraining_triplets(cfg)
    return pretrain_weights(cfg, triplets, output_dir, loggers=[])


def _with_ablation(cfg: DictConfig, replicate_index: int) -> bool:
    """Whether replicate `replicate_index` runs Table 5 (protocol.ablation.replicates)."""
    count = cfg.protocol.ablation.replicates
    count = int(cfg.protocol.replicates) if count is None else int(count)
    return bool(_ablation_variants(cfg)) and replicate_index < count


def _run_unit(cfg: DictConfig, output_dir: Path, strategy_cfgs: Mapping[str, DictConfig]) -> Path:
    """One unit of a fan-out (protocol.fanout): replicate r's runs of one strategy, into the
    shared folder; returns the replicate's folder. Parallel units pre-train once, through the
    cache's lock (deploy.pretraining)."""
    fanout = cfg.protocol.fanout
    replicate_index, strategy = int(fanout.replicate), str(fanout.strategy)
    all_replicates = replicates(cfg)
    if not 0 <= replicate_index < len(all_replicates):
        raise ConfigError(
            f"protocol.fanout.replicate={replicate_index}: the protocol has replicates "
            f"0..{len(all_replicates) - 1}"
        )
    if strategy not in protocol_strategies(cfg):
        raise ConfigError(
            f"protocol.fanout.strategy={strategy!r} is not deployed by the protocol "
            f"({protocol_strategies(cfg)})"
        )
    if not pretraining_options(cfg).cache:
        raise ConfigError(
            "pretraining.cache=false: the units of a fan-out share one pre-training through "
            "the cache, set pretraining.cache=true"
        )
    replicate = all_replicates[replicate_index]
    weights = _shared_weights(cfg, output_dir)
    _run_replicate(
        cfg,
        replicate,
        strategy_cfgs,
        output_dir,
        weights,
        _with_ablation(cfg, replicate_index),
        only_strategy=strategy,
    )
    return output_dir / replicate.folder


def _run_protocol(
    cfg: DictConfig,
    output_dir: Path,
    strategy_cfgs: Mapping[str, DictConfig],
    command: str | None,
    merge: bool,
) -> Path:
    started = time.perf_counter()
    protocol, pretrain = cfg.protocol, str(cfg.protocol.pretraining)
    all_replicates = replicates(cfg)
    # a fan-out's merge deploys nothing: every unit's runs must be finished
    if merge and (unfinished := _unfinished_units(cfg, output_dir)):
        units = "; ".join(
            f"replicate {r}, strategy {s!r} ({len(runs)} runs, e.g. {runs[0]})"
            for (r, s), runs in unfinished.items()
        )
        raise UnfinishedUnitError(
            f"the fan-out in {output_dir} is not complete: {units}. Run the same fan-out "
            "command again: it resumes the units that are not done, then merges"
        )
    output_dir.mkdir(parents=True, exist_ok=True)
    loggers = build_loggers(cfg.get("logger"))
    for logger in loggers:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    weights = _shared_weights(cfg, output_dir)
    has_ablation = any(_with_ablation(cfg, replicate.index) for replicate in all_replicates)

    entries, records, streams, forgetting = [], [], None, []
    for replicate in all_replicates:
        entry, run_records, rep_streams, rep_forgetting = _run_replicate(
            cfg,
            replicate,
            strategy_cfgs,
            output_dir,
            weights,
            _with_ablation(cfg, replicate.index),
        )
        if streams is not None and rep_streams != streams:
            raise ValueError(
                f"replicate {replicate.index} changes the scenes' environments, so its streams "
                "differ from replicate 0's: a replicate must keep every scene's environment"
            )
        streams = rep_streams
        entries.append(entry)
        records += run_records
        forgetting.append(rep_forgetting)

    strategies = [str(s) for s in protocol.strategies]
    non_adapting = [
        s
        for s in strategies
        if getattr(get_class(strategy_cfgs[s]._target_), "adapts", True) is False
    ]
    pretraining = pretraining_time(output_dir)
    result = ProtocolResult(
        git=git_revision(),
        command=command,
        pretraining=pretrain,
        replicates_vary=varies(protocol),
        replicate_pretraining=bool(protocol.replicate_pretraining),
        segment_lengths_m=[float(length) for length in protocol.segment_lengths_m],
        update_cycles=int(cfg.adaptation.update_cycles),
        strategies=strategies,
        reference_strategy=str(protocol.reference_strategy),
        non_adapting_strategies=non_adapting,
        aq_streams=[list(s) for s in streams.aq_streams],
        rq_pairs=[[list(s), list(r)] for s, r in streams.rq_pairs],
        table_rows=[[list(s), used_for] for s, used_for in streams.table_streams],
        pretrained_weights=None if weights is None else str(weights),
        replicates=entries,
        ablation=_ablation_summary(cfg, entries) if has_ablation else None,
        depth_forgetting=forgetting_section(
            _forgetting_stream(cfg, streams),
            strategies,
            forgetting,
            [replicate.index for replicate in all_replicates],
        ),
        runs=records,
        config=_resolved(cfg),
        summary=_score_summary(strategies, str(protocol.reference_strategy), entries),
        wall_seconds=time.perf_counter() - started,
        pretraining_seconds=pretraining.seconds,
        compute_seconds=pretraining.seconds
        + sum(record["compute_seconds"] or 0.0 for record in records),
        elapsed_seconds=_elapsed_seconds(records, pretraining, time.perf_counter() - started),
    )
    path = output_dir / "protocol.json"
    result.write(path)
    tables = report.build_tables(result)
    for name, table in tables.items():
        table.write(output_dir / "tables", name)
    figures.draw_figures(result, output_dir / "figures")
    publish_results(loggers, tables, result.summary["scores"], output_dir / "figures")
    for name in tables:
        print((output_dir / "tables" / f"{name}.md").read_text())
    print(f"run folder: {output_dir.resolve()} (protocol.json, tables/, figures/, replicate_*/)")
    return path
