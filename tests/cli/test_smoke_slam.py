"""`python train.py experiment=smoke_slam`: the smoke through the pose-graph backend closes the
loop scene's loop and writes a non-empty map, with no hand-typed overrides; its console names
the scenes and holds none of the third-party notices a user cannot act on."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import viser
from tests.testing.configs import compose_config

from continual_slam.deploy.validation import validate_adaptation_config
from continual_slam.slam.dense_map import read_ply
from continual_slam.viewer import drawing
from continual_slam.viewer.run_folder import load_scene
from continual_slam.viewer.scene_view import SceneView

LOOP_SCENE = "02_smoke_loop_smoke_loop_00"
UNACTIONABLE = (  # continual_slam.deploy.console and deploy.wandb_logger remove these
    "litlogger",
    "val_dataloader",
    "LeafSpec",
    "anonymous setting",
    "IterableDataset",
    "GPU available",
    "Epoch 0",
)


# About 50 s on the 2-core machine. strategy=fixed (no online updates) keeps it short; the
# verifier's threshold follows the networks' own odometry error, so it is the same check.
def test_smoke_slam_accepts_its_loop_writes_a_map_and_keeps_the_console_quiet(repo_root, tmp_path):
    run_dir = tmp_path / "run"
    command = [
        sys.executable,
        "train.py",
        "experiment=smoke_slam",
        "strategy=fixed",
        "logger=wandb",
        f"stream.cache_dir={tmp_path / 'scenes'}",
        f"pretraining.cache_dir={tmp_path / 'pretrained'}",
        f"hydra.run.dir={run_dir}",
    ]
    env = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    result = subprocess.run(
        command, cwd=repo_root, capture_output=True, text=True, timeout=300, env=env
    )
    assert result.returncode == 0, result.stderr[-4000:]
    folder = run_dir / "scenes" / LOOP_SCENE
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["loops_accepted"] >= 1, metrics
    loops = json.loads((folder / "loops.json").read_text())["loops"]
    for loop in loops:
        if loop["reason"] == "accepted":  # the second lap (from frame 68) revisits the first
            assert loop["frame_later"] >= 68 and loop["frame_earlier"] <= 15, loop
    points, _ = read_ply(folder / "map.ply")
    assert len(points) == metrics["map_points"] > 0
    # what cslam view shows of it: every used frame's picture, the map, the accepted loops
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = SceneView(server.scene, load_scene(folder))
        assert sorted(view.data.images) == list(view.data.frame_indices)
        assert len(server.scene.get_handle_by_name(drawing.NODE_MAP).points) == len(points)
        accepted = server.scene.get_handle_by_name(drawing.NODE_LOOPS_ACCEPTED).points
        assert len(accepted) == metrics["loops_accepted"]
    finally:
        server.stop()
    console = result.stdout + result.stderr
    assert f"scene 3/3 {LOOP_SCENE}:" in console and "pre-training on cityscapes_like" in console
    shown = [notice for notice in UNACTIONABLE if notice in console]
    assert not shown, f"the console shows {shown}:\n{console[-3000:]}"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("slam.verifier.threshold=fixed", "must be 'relative'"),
        ("slam.verifier.max_error_ratio=0", "max_error_ratio must be positive"),
        ("slam.verifier.reference_window=0", "reference_window"),
    ],
)
def test_bad_verifier_settings_are_refused(override, message):
    cfg = compose_config("train", ["experiment=smoke_slam", override])
    with pytest.raises(ValueError, match=message):
        validate_adaptation_config(cfg)
