"""The deployment library from Python objects alone, against the config-driven job."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import lightning as L
import pytest
import torch
from omegaconf import open_dict
from tests.testing.configs import compose_config

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.buffers import UnboundedBuffer
from continual_slam.data.toy import ToyScene
from continual_slam.deploy.adapt import run_adaptation
from continual_slam.deploy.stream import Deployment, cpu_trainer, run_stream
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.slam import OdometryBackend
from continual_slam.strategies import DualNetworkStrategy, ExpertStrategy

SEEDS = (0, 1)
SIZE = {"num_frames": 4, "height": 32, "width": 64}  # two adapted frames per scene
# values that vary between runs of the same computation
TIMED = {"seconds_per_frame", "wall_seconds", "slam_seconds_per_frame", "slam_outputs_seconds"}


def _scenes() -> list[ToyScene]:
    return [ToyScene(**SIZE, seed=s, environment=f"env{s}") for s in SEEDS]


def _deploy_from_python(strategy_cls, output_dir: Path) -> Path:
    L.seed_everything(0, workers=True)  # as train.py does with seed=0, before the networks
    uses_replay = strategy_cls.uses_replay
    strategy = strategy_cls(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4, betas=(0.9, 0.999)),
        buffer=UnboundedBuffer(seed=0) if uses_replay else None,
    )
    deployment = Deployment(
        strategy,
        SelfSupervisedLoss(automask=False),  # adaptation.automask: false, the default
        OdometryBackend(),
        AdaptationOptions(update_cycles=2),
        trainer=cpu_trainer(output_dir, [], progress_bar=False),
        figures=False,  # outputs.figures=false
    )
    return run_stream(deployment, _scenes(), output_dir)


def _deploy_from_config(strategy: str, output_dir: Path) -> Path:
    cfg = compose_config(
        "train",
        [
            "dataset=toy",
            "stream=single",
            "slam=odometry",  # OdometryBackend(), as the Python objects
            "logger=none",
            f"strategy={strategy}",
            "adaptation.update_cycles=2",
            "trainer.enable_progress_bar=false",
            "outputs.figures=false",
        ],
    )
    with open_dict(cfg):
        cfg.stream.scenes = [
            {**cfg.dataset, **SIZE, "seed": s, "environment": f"env{s}"} for s in SEEDS
        ]
    return run_adaptation(cfg, output_dir)


def _scene_files(run_dir: Path) -> dict[str, bytes | dict]:
    files: dict[str, bytes | dict] = {}
    for path in sorted((run_dir / "scenes").rglob("*")):
        name = str(path.relative_to(run_dir))
        if path.suffix == ".txt":
            files[name] = path.read_bytes()
        elif path.name == "metrics.json":
            metrics = json.loads(path.read_text())
            files[name] = {k: v for k, v in metrics.items() if k not in TIMED}
    return files


@pytest.mark.parametrize(
    "strategy_cls, name", [(DualNetworkStrategy, "dual"), (ExpertStrategy, "expert")]
)
def test_a_two_scene_stream_from_python_objects_equals_the_config_job(
    tmp_path: Path, strategy_cls, name
):
    from_python = _deploy_from_python(strategy_cls, tmp_path / "python")
    from_config = _deploy_from_config(name, tmp_path / "config")
    python_files, config_files = _scene_files(from_python.parent), _scene_files(from_config.parent)
    assert len([f for f in python_files if f.endswith("trajectory.txt")]) == len(SEEDS)
    assert python_files == config_files
    rows = [json.loads(p.read_text())["scenes"] for p in (from_python, from_config)]
    assert [r["scene"] for r in rows[0]] == [r["scene"] for r in rows[1]]
    assert [r["ate_m"] for r in rows[0]] == [r["ate_m"] for r in rows[1]]


def test_a_python_run_folder_resumes_after_its_last_finished_scene(tmp_path: Path):
    summary = _deploy_from_python(ExpertStrategy, tmp_path)
    first = json.loads(summary.read_text())["scenes"]
    trajectory = (tmp_path / "scenes" / first[1]["scene"] / "trajectory.txt").read_bytes()
    again = _deploy_from_python(ExpertStrategy, tmp_path)  # everything done: nothing re-run
    assert json.loads(again.read_text())["scenes"] == first
    assert (tmp_path / "scenes" / first[1]["scene"] / "trajectory.txt").read_bytes() == trajectory
