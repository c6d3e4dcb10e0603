"""The protocol runner: every strategy over every stream AQ and RQ need, then tables and figures.

Per strategy (and update-cycle count of the ablation) the needed streams form a prefix tree
(plan.plan_runs); each run is one call of run_adaptation in `runs/<strategy>_c<c>/<run>/`, the
root runs starting fresh from the weights pre-trained once here, the others from their parent
run's saved state (init_state). Errors are measured on each stream's last scene with
`protocol.segment_lengths_m`. A stopped protocol resumes: finished scenes are not run again.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.cli.adapt import run_adaptation
from continual_slam.cli.build import build_loggers
from continual_slam.cli.pretraining_stage import (
    build_pretraining_triplets,
    pretrain_weights,
    wants_pretraining,
)
from continual_slam.evaluation.continual_metrics import Stream, continual_scores, format_stream
from continual_slam.evaluation.protocol import figures, report
from continual_slam.evaluation.protocol.measure import (
    load_scene_trajectories,
    relative_step_errors_percent,
    scene_errors,
)
from continual_slam.evaluation.protocol.plan import (
    PlannedRun,
    ProtocolStreams,
    plan_runs,
    protocol_streams,
)
from continual_slam.evaluation.protocol.publish import publish_results

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Variant:
    """A strategy at one number of update cycles c."""

    strategy: str
    update_cycles: int

    @property
    def folder(self) -> str:
        return f"{self.strategy}_c{self.update_cycles}"


def validate_protocol_config(cfg: DictConfig, strategy_cfgs: Mapping[str, DictConfig]) -> None:
    """Refuse unknown scene or strategy names and impossible values before any run starts."""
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
    strategies = list(protocol.strategies)
    if not strategies or len(set(strategies)) != len(strategies):
        raise ValueError(f"protocol.strategies must name distinct strategies, got {strategies}")
    cycles = [int(c) for c in protocol.ablation.update_cycles]
    if any(c < 1 for c in [*cycles, int(cfg.adaptation.update_cycles)]):
        raise ValueError(f"update cycles must be at least 1, got {cycles}")
    if cycles and not protocol.ablation.streams:
        raise ValueError("protocol.ablation.update_cycles needs protocol.ablation.streams")
    wanted = set(strategies) | ({str(protocol.ablation.strategy)} if cycles else set())
    missing = sorted(wanted - set(strategy_cfgs))
    if missing:
        raise ValueError(f"no strategy config given for {missing}")
    if not list(protocol.segment_lengths_m) or min(protocol.segment_lengths_m) <= 0:
        raise ValueError(
            f"protocol.segment_lengths_m must be positive, got {list(protocol.segment_lengths_m)}"
        )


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
    container["init_state"] = None if init_state is None else str(init_state)
    container["pretraining"]["run"] = "never"
    if weights is not None:
        container["model"]["weights"] = {"path": str(weights), "format": "native"}
    return OmegaConf.create(container)


def _needed_streams(cfg: DictConfig, streams: ProtocolStreams) -> dict[Variant, list[Stream]]:
    """The streams each variant runs: all rows of Table 3 for every strategy at the configured
    c, the ablation streams for the ablation strategy at each of its c."""
    protocol, pretrain = cfg.protocol, str(cfg.protocol.pretraining)
    main = [stream for stream, _ in streams.table_streams]
    main.append((pretrain, *protocol.retention_figure.stream))
    needed: dict[Variant, list[Stream]] = {}
    for strategy in protocol.strategies:
        needed[Variant(str(strategy), int(cfg.adaptation.update_cycles))] = list(main)
    for cycles in protocol.ablation.update_cycles:
        variant = Variant(str(protocol.ablation.strategy), int(cycles))
        ablation = [(pretrain, *stream) for stream in protocol.ablation.streams]
        needed.setdefault(variant, []).extend(ablation)
    return needed


def _execute(
    cfg: DictConfig,
    strategy_cfgs: Mapping[str, DictConfig],
    variant: Variant,
    runs: list[PlannedRun],
    output_dir: Path,
    weights: Path | None,
) -> tuple[dict[Stream, Path], list[dict]]:
    """Run the planned runs in order; returns each stream's scene folder and a run record."""
    run_dirs: dict[Stream, Path] = {}
    scene_dirs: dict[Stream, Path] = {}
    records = []
    for run in runs:
        run_dir = output_dir / "runs" / variant.folder / run.name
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
        summary_path = run_adaptation(run_cfg, run_dir)
        rows = json.loads(summary_path.read_text())["scenes"]
        for stream, row in zip(run.streams, rows, strict=True):
            scene_dirs[stream] = run_dir / "scenes" / row["scene"]
        run_dirs[run.end] = run_dir
        records.append(
            {
                "strategy": variant.strategy,
                "update_cycles": variant.update_cycles,
                "start": list(run.start),
                "scenes": list(run.scenes),
                "init_state": None if init_state is None else str(init_state),
                "run_dir": str(run_dir),
                "wall_seconds": time.perf_counter() - started,
            }
        )
    return scene_dirs, records


def _scores(errors: Mapping[Stream, Mapping], streams: ProtocolStreams) -> dict | None:
    """continual_scores, or None where a needed stream has no t_err / r_err."""
    needed = [*streams.aq_streams, *(s for pair in streams.rq_pairs for s in pair)]
    if any(errors[s]["t_err_percent"] is None for s in needed):
        return None
    pairs = {s: (errors[s]["t_err_percent"], errors[s]["r_err_deg_per_100m"]) for s in needed}
    return continual_scores(pairs, streams.aq_streams, streams.rq_pairs)


def _ablation_rows(cfg: DictConfig, errors: Mapping[Variant, Mapping]) -> list[dict]:
    """Per c of the ablation: adapted frames per second over its streams (relative to the first
    c) and the errors."""
    protocol, pretrain = cfg.protocol, str(cfg.protocol.pretraining)
    streams = [(pretrain, *stream) for stream in protocol.ablation.streams]
    rows = []
    for cycles in protocol.ablation.update_cycles:
        measured = errors[Variant(str(protocol.ablation.strategy), int(cycles))]
        frames = sum(measured[s]["frames_used"] for s in streams)
        seconds = sum(
            measured[s]["seconds_per_frame"] * measured[s]["frames_used"] for s in streams
        )
        rows.append(
            {
                "update_cycles": int(cycles),
                "frames_per_second": frames / max(seconds, 1e-9),
                "errors": {s: measured[s] for s in streams},
            }
        )
    for row in rows:
        row["relative_fps"] = row["frames_per_second"] / rows[0]["frames_per_second"]
    return rows


def _retention_figures(
    cfg: DictConfig,
    scenes: Mapping[str, object],
    scene_dirs_of: Mapping[str, Mapping[Stream, Path]],
    figures_dir: Path,
) -> dict:
    """Fig. 5 and 6 over the retention figure stream; returns their numbers."""
    protocol = cfg.protocol
    stream = (str(protocol.pretraining), *protocol.retention_figure.stream)
    scene = scenes[stream[-1]]
    estimates, step_errors, gt = {}, {}, None
    for strategy, scene_dirs in scene_dirs_of.items():
        trajectories = load_scene_trajectories(scene_dirs[stream], scene)
        estimates[strategy] = trajectories.pred_T_world_cam
        gt = trajectories.gt_T_world_cam
        if gt is not None:
            frames = trajectories.frame_indices[1:]
            keep = frames <= int(protocol.retention_figure.frames)
            errors = relative_step_errors_percent(gt, trajectories.pred_T_world_cam)
            step_errors[strategy] = (frames[keep], errors[keep])
    title = f"{stream[-1]} after {format_stream(stream[:-1])}"
    figures.plot_retention_trajectories(
        figures_dir / "retention_trajectory.png", estimates, gt, title
    )
    figures.plot_retention_errors(figures_dir / "retention_error.png", step_errors, title)
    return {
        "stream": list(stream),
        "relative_step_error_percent": {
            strategy: {"frames": f.tolist(), "error_percent": e.tolist()}
            for strategy, (f, e) in step_errors.items()
        },
    }


def run_protocol(
    cfg: DictConfig, output_dir: Path, strategy_cfgs: Mapping[str, DictConfig]
) -> Path:
    """Run the protocol of `cfg.protocol` into `output_dir`; returns protocol.json's path.

    strategy_cfgs: the `strategy` config node of every strategy named in the protocol.
    """
    validate_protocol_config(cfg, strategy_cfgs)
    protocol, pretrain = cfg.protocol, str(cfg.protocol.pretraining)
    output_dir.mkdir(parents=True, exist_ok=True)
    loggers = build_loggers(cfg.get("logger"))
    for logger in loggers:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    scenes = {str(name): instantiate(protocol.scenes[name]) for name in protocol.scenes}
    environment_of = {name: str(scene.environment) for name, scene in scenes.items()}
    streams = protocol_streams(
        pretrain,
        list(protocol.adaptation_scenes),
        list(protocol.retention_sequence),
        environment_of,
    )
    weights = None
    if wants_pretraining(cfg):
        triplets, _ = build_pretraining_triplets(cfg)
        weights = pretrain_weights(cfg, triplets, output_dir, loggers=[])
    lengths_m = [float(length) for length in protocol.segment_lengths_m]

    errors: dict[Variant, dict[Stream, dict]] = {}
    scene_dirs_of: dict[str, dict[Stream, Path]] = {}
    records = []
    for variant, needed in _needed_streams(cfg, streams).items():
        scene_dirs, run_records = _execute(
            cfg, strategy_cfgs, variant, plan_runs(needed), output_dir, weights
        )
        records += run_records
        errors[variant] = {
            stream: scene_errors(folder, scenes[stream[-1]], lengths_m)
            for stream, folder in scene_dirs.items()
        }
        if variant.update_cycles == int(cfg.adaptation.update_cycles):
            scene_dirs_of[variant.strategy] = scene_dirs

    strategies = [str(s) for s in protocol.strategies]
    main_errors = {s: errors[Variant(s, int(cfg.adaptation.update_cycles))] for s in strategies}
    scores = {s: _scores(main_errors[s], streams) for s in strategies}
    non_adapting = [
        s
        for s in strategies
        if getattr(get_class(strategy_cfgs[s]._target_), "adapts", True) is False
    ]
    tables = {
        "errors": report.errors_table(streams.table_streams, main_errors, strategies, lengths_m),
        "aq": report.aq_table(scores, lengths_m),
        "rq": report.rq_table(scores, non_adapting, lengths_m),
    }
    ablation_rows = _ablation_rows(cfg, errors) if protocol.ablation.update_cycles else []
    if ablation_rows:
        ablation_streams = [(pretrain, *stream) for stream in protocol.ablation.streams]
        tables["update_cycles"] = report.update_cycles_table(
            str(protocol.ablation.strategy), ablation_rows, ablation_streams, lengths_m
        )
    for name, table in tables.items():
        table.write(output_dir / "tables", name)
    figure_numbers = _retention_figures(
        cfg, scenes, {s: scene_dirs_of[s] for s in strategies}, output_dir / "figures"
    )

    def by_stream(measured: Mapping[Stream, dict]) -> dict:
        return {format_stream(stream): values for stream, values in measured.items()}

    result = {
        "pretraining": pretrain,
        "scenes": {
            name: {"environment": environment_of[name], "scene_name": str(scene.scene_name)}
            for name, scene in scenes.items()
        },
        "segment_lengths_m": lengths_m,
        "update_cycles": int(cfg.adaptation.update_cycles),
        "strategies": strategies,
        "non_adapting_strategies": non_adapting,
        "aq_streams": [list(s) for s in streams.aq_streams],
        "rq_pairs": [[list(s), list(r)] for s, r in streams.rq_pairs],
        "pretrained_weights": None if weights is None else str(weights),
        "errors": {s: by_stream(main_errors[s]) for s in strategies},
        "scores": scores,
        "ablation": {
            "strategy": str(protocol.ablation.strategy),
            "rows": [{**row, "errors": by_stream(row["errors"])} for row in ablation_rows],
        },
        "figures": figure_numbers,
        "runs": records,
    }
    path = output_dir / "protocol.json"
    atomic_write_bytes(path, (json.dumps(result, indent=2) + "\n").encode())
    publish_results(loggers, tables, scores, output_dir / "figures")
    for name in tables:
        print((output_dir / "tables" / f"{name}.md").read_text())
    return path
