"""What a deployment writes: per scene `scenes/NN_<environment>_<scene>/` (trajectory.txt in
KITTI format, frame_indices.txt, metrics.json, trajectory.png, ground_truth.txt where the scene
has ground truth, the per-frame frames.csv and diagnostics.png, the SLAM backend's outputs,
overlay.mp4 with outputs.video) and
per run summary.json, summary.png and the printed table; the scene scalars, the frames table and
the figures also reach the loggers (W&B, CSV). Without figures (outputs.figures=false) the PNG
files are left out; the files they are drawn from are written all the same."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from lightning.pytorch.loggers import Logger, WandbLogger

from continual_slam.adaptation.scene import SceneAdaptation
from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.deploy.depth_evaluation import DepthForgetting
from continual_slam.evaluation.depth_metrics import summarise_depth_scores
from continual_slam.evaluation.frame_diagnostics import (
    addon_count_totals,
    frames_table,
    mean_update_steps,
    plot_frame_diagnostics,
    with_ground_truth_steps,
    write_frames_csv,
)
from continual_slam.evaluation.overlay import write_overlay_video
from continual_slam.evaluation.plots import plot_trajectory_top_down
from continual_slam.evaluation.run_summary import format_summary_table, plot_run_summary
from continual_slam.evaluation.trajectory_io import format_kitti_poses
from continual_slam.evaluation.trajectory_metrics import scene_trajectory_metrics
from continual_slam.provenance import git_revision
from continual_slam.slam import SceneGroundTruth


class RunWriter:
    """Writes a run folder; `summary` holds one row per finished scene. `figures`: draw
    trajectory.png, diagnostics.png and summary.png.

    On resume (`resuming`: the folder holds saved state; `completed_scenes`: its finished
    scenes) the rows are read back from those scenes' own metrics.json, and the depth-forgetting
    rows from summary.json are kept for them (and the start) alone: summary.json is written
    before the state that finishes a scene, so a run killed in between lists a scene the state
    did not finish, which is dropped here and run again, and never lacks one the state
    finished. A fresh start keeps nothing of a summary.json an earlier, failed start left."""

    def __init__(
        self,
        output_dir: Path,
        loggers: list[Logger] | None = None,
        figures: bool = True,
        completed_scenes: Sequence[str] = (),
        resuming: bool = True,
    ) -> None:
        self.output_dir = Path(output_dir)
        self.loggers = list(loggers or [])
        self.figures = figures
        self.summary: list[dict] = [self._finished_row(name) for name in completed_scenes]
        path = self.output_dir / "summary.json"
        saved = json.loads(path.read_text()) if path.exists() and resuming else {}
        kept = {"start", *completed_scenes}
        #: the depth-forgetting rows so far (`DepthForgetting.rows`), for a resume
        #: the earlier calls' time on this run, from their summary.json (`compute_seconds`, or
        #: one call's `wall_seconds` in a file written before it was kept)
        self.earlier_seconds = float(saved.get("compute_seconds", saved.get("wall_seconds")) or 0)
        #: the earlier calls' spans ({"ended_unix", "seconds"} each); None where a call of a
        #: version that kept none ran on the run (its time is in earlier_seconds only)
        self.earlier_calls: list[dict] | None = (
            saved["calls"] if "calls" in saved else None if self.earlier_seconds else []
        )
        self.depth_forgetting_rows: list[dict] = [
            row
            for row in (saved.get("depth_forgetting") or {}).get("rows", [])
            if row.get("after") in kept
        ]

    def _finished_row(self, folder_name: str) -> dict:
        """A finished scene's summary row, from its metrics.json."""
        path = self.output_dir / "scenes" / folder_name / "metrics.json"
        if not path.is_file():
            raise ValueError(
                f"{path} is missing, but the run's saved progress lists scene {folder_name} as "
                "finished: the run folder is damaged"
            )
        return {"scene": folder_name, **json.loads(path.read_text())}

    def write_scene(
        self, folder_name: str, adaptation: SceneAdaptation, scene, wall_s: float, step: int
    ) -> dict:
        """All of one finished scene's files and logged values; returns its metrics."""
        folder = self.output_dir / "scenes" / folder_name
        metrics = write_scene_outputs(folder, adaptation, scene, wall_s, self.figures)
        for logger in self.loggers:
            logger.log_metrics(
                {f"scene/{k}": v for k, v in metrics.items() if isinstance(v, int | float)},
                step=step,
            )
        columns, rows = write_frame_diagnostics(folder, adaptation, scene, self.figures)
        log_frame_diagnostics(self.loggers, folder, columns, rows, step, self.figures)
        write_overlay_video(folder)  # when the scene recorded its frames
        self.summary.append({"scene": folder_name, **metrics})
        return metrics

    def write_summary(
        self, command: str | None, wall_seconds: float, forgetting: DepthForgetting | None = None
    ) -> Path:
        """summary.json: the scene rows and where they came from (git revision, the command
        line, the wall time of this call, `compute_seconds`: that of every call on the run so
        far, a resumed run's earlier calls up to their last summary included, and `calls`: when
        each ended (Unix time) and how long it took, None once a call kept none), and the
        depth-forgetting report when tracked."""
        this_call = {"ended_unix": time.time(), "seconds": wall_seconds}
        content = {
            "scenes": self.summary,
            "git": git_revision(),
            "command": command,
            "wall_seconds": wall_seconds,
            "compute_seconds": self.earlier_seconds + wall_seconds,
            "calls": None if self.earlier_calls is None else [*self.earlier_calls, this_call],
        }
        if forgetting is not None:
            content["depth_forgetting"] = forgetting.report()
        path = self.output_dir / "summary.json"
        atomic_write_bytes(path, (json.dumps(content, indent=2) + "\n").encode())
        return path

    def finish(self, forgetting: DepthForgetting | None = None) -> None:
        """summary.png and depth_forgetting.png (to the loggers too), and on the console the
        summary table and the run folder's path."""
        figures = []
        if self.summary and self.figures:
            figures.append(("summary", self.output_dir / "summary.png"))
            plot_run_summary(figures[-1][1], self.output_dir / "scenes", self.summary)
        if forgetting is not None and forgetting.rows and self.figures:
            figures.append(("depth_forgetting", self.output_dir / "depth_forgetting.png"))
            forgetting.plot(figures[-1][1])
        for key, figure in figures:
            for logger in self.loggers:
                if isinstance(logger, WandbLogger):
                    logger.log_image(key=key, images=[str(figure)])
        print(format_summary_table(self.summary))
        print(f"run folder: {self.output_dir.resolve()} (summary.json, scenes/, state/)")


def write_scene_outputs(
    folder: Path, adaptation: SceneAdaptation, scene, wall_s: float, figure: bool = True
) -> dict:
    """Trajectory, frame indices, metrics.json and (with `figure`) trajectory.png of one
    finished scene."""
    folder.mkdir(parents=True, exist_ok=True)
    frame_indices, pred_T_world_cam = adaptation.slam.trajectory()
    atomic_write_bytes(folder / "trajectory.txt", format_kitti_poses(pred_T_world_cam).encode())
    atomic_write_bytes(
        folder / "frame_indices.txt", "".join(f"{i}\n" for i in frame_indices).encode()
    )
    metrics: dict = {
        "environment": adaptation.scene.environment,
        "frames_total": adaptation.frames_total,
        "frames_used": adaptation.frames_used,
        "frames_skipped": adaptation.frames_skipped,
        "frames_unreadable": len(adaptation.unreadable_frames),
        "speed_source": getattr(scene, "speed_source_description", None),
        "unreadable_frame_indices": adaptation.unreadable_frames,
        "nonfinite_updates": adaptation.nonfinite_updates,
        **adaptation.input_guard.counts,
        "seconds_per_frame": adaptation.seconds_adapting / max(adaptation.frames_used, 1),
        "update_steps_mean": mean_update_steps(adaptation.frame_records),
        **addon_count_totals(adaptation.frame_records),
        **summarise_depth_scores(
            [r.depth_score for r in adaptation.frame_records if r.depth_score]
        ),
        "wall_seconds": wall_s,
        **adaptation.async_summary(),
        **adaptation.slam.summary(),
    }
    started = time.perf_counter()
    metrics.update(adaptation.slam.write_outputs(folder, scene_ground_truth(scene), figure))
    # the backend's share of the scene: per frame (inside seconds_per_frame) and at its end
    metrics["slam_seconds_per_frame"] = adaptation.seconds_in_slam / max(adaptation.frames_used, 1)
    metrics["slam_outputs_seconds"] = time.perf_counter() - started
    gt_all = getattr(scene, "ground_truth_T_world_cam", None)
    gt = None
    if gt_all is not None and len(frame_indices) >= 2:
        gt = np.asarray(gt_all)[frame_indices]
        times = getattr(scene, "times_s", None)
        times = None if times is None else np.asarray(times)[frame_indices]
        metrics.update(scene_trajectory_metrics(gt, pred_T_world_cam, times))
        _, odometry_T_world_cam = adaptation.slam.odometry_trajectory()
        metrics["ate_m_odometry"] = scene_trajectory_metrics(gt, odometry_T_world_cam, times)[
            "ate_m"
        ]
        gt = np.linalg.inv(gt[0]) @ gt
        atomic_write_bytes(folder / "ground_truth.txt", format_kitti_poses(gt).encode())
    else:
        metrics.update(
            {
                "t_err_percent": None,
                "r_err_deg_per_100m": None,
                "ate_m": None,
                "rpe_trans_m": None,
                "ate_m_odometry": None,
            }
        )
    atomic_write_bytes(folder / "metrics.json", (json.dumps(metrics, indent=2) + "\n").encode())
    if figure:
        plot_trajectory_top_down(folder / "trajectory.png", pred_T_world_cam, gt, folder.name)
    return metrics


def scene_ground_truth(scene) -> SceneGroundTruth:
    """What the scene knows of the truth for the SLAM backend's outputs (map scoring)."""
    return SceneGroundTruth(
        T_world_cam=getattr(scene, "ground_truth_T_world_cam", None),
        depth_m=scene.depth_m if getattr(scene, "has_depth", False) else None,
    )


def write_frame_diagnostics(
    folder: Path, adaptation: SceneAdaptation, scene, figure: bool = True
) -> tuple[list[str], list[list]]:
    """frames.csv and (with `figure`) diagnostics.png of one finished scene (ground-truth steps
    where the scene has ground truth); returns the CSV's columns and rows."""
    records = adaptation.frame_records
    gt_T_world_cam = getattr(scene, "ground_truth_T_world_cam", None)
    if gt_T_world_cam is not None:
        records = with_ground_truth_steps(records, gt_T_world_cam)
    learners = [learner.name for learner in adaptation.strategy.updating_learners()]
    write_frames_csv(folder / "frames.csv", records, learners)
    if figure:
        plot_frame_diagnostics(folder / "diagnostics.png", records, learners, folder.name)
    return frames_table(records, learners)


def log_frame_diagnostics(
    loggers: list[Logger],
    folder: Path,
    columns: list[str],
    rows: list[list],
    step: int,
    figure: bool = True,
) -> None:
    """The scene's frames.csv as a W&B table and (with `figure`) its diagnostics.png as an
    image (the per-frame scalars reached every logger while the scene ran)."""
    for logger in loggers:
        if isinstance(logger, WandbLogger):
            key = f"scene/{folder.name}"
            logger.log_table(key=f"{key}/frames", columns=columns, data=rows, step=step)
            if figure:
                logger.log_image(
                    key=f"{key}/diagnostics", images=[str(folder / "diagnostics.png")], step=step
                )
