"""The extension recipes of docs/extending/, run as written.

Every fenced code block with a title (```python title="my_buffers/env_balanced_fifo.py") is
written to that path under tmp_path: the Python files form packages put on sys.path, the YAML
files a conf/ folder added to Hydra's search path. The project's config is then composed with
the recipe's group option and a tiny deployment of two toy-sized scenes checks that the
component was really used. Each page's titles are listed here, so a page that loses a block
fails.
"""

from __future__ import annotations

import csv
import io
import json
import re
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf, open_dict
from tests.testing.configs import compose_config

from continual_slam.data import CorruptImageError, Frame
from continual_slam.data.toy import ToyScene
from continual_slam.deploy.adapt import run_adaptation
from continual_slam.evaluation.trajectory_io import read_kitti_poses
from continual_slam.registry import REGISTRIES
from continual_slam.run_state import load_run_state

RECIPES = Path(__file__).resolve().parents[2] / "docs" / "extending"

TITLES = {
    "buffer.md": {"my_buffers/env_balanced_fifo.py", "conf/buffer/env_balanced_fifo.yaml"},
    "dataset.md": {"my_datasets/frame_list.py", "conf/dataset/frame_list.yaml"},
    "slam_backend.md": {"my_slam/smoothed_odometry.py", "conf/slam/smoothed_odometry.yaml"},
    "strategy.md": {"my_strategies/my_replay.py", "conf/strategy/my_replay.yaml"},
    "addon.md": {"my_addons/l2_anchor.py", "conf/addon/l2_anchor.yaml"},
}

# A deployment of a few seconds: no pre-training stage, no logger, two update cycles.
TINY_RUN = [
    "stream=single",
    "logger=none",
    "adaptation.update_cycles=2",
    "trainer.enable_progress_bar=false",
    "outputs.figures=false",
]
TOY_SCENE = ["dataset=toy", "dataset.num_frames=6", "dataset.height=32", "dataset.width=64"]
FRAMES, HEIGHT, WIDTH = 6, 32, 64

_OPENING = re.compile(r"^(?P<indent>[ ]*)(?P<fence>`{3,}|~{3,})(?P<info>[^`]*)$")
_TITLE = re.compile(r'\btitle="(?P<title>[^"]+)"')


def titled_blocks(page: Path) -> dict[str, str]:
    """{title: code} of the page's fenced blocks whose info string has title="..."."""
    lines = page.read_text().splitlines()
    blocks: dict[str, str] = {}
    position = 0
    while position < len(lines):
        opening = _OPENING.match(lines[position])
        position += 1
        if opening is None:
            continue
        fence, indent = opening["fence"], len(opening["indent"])
        closing = re.compile(rf"^[ ]*{re.escape(fence[0])}{{{len(fence)},}}[ ]*$")
        start = position
        while position < len(lines) and not closing.match(lines[position]):
            position += 1
        assert position < len(lines), f"{page.name}: the block opened on line {start} is not closed"
        title = _TITLE.search(opening["info"])
        if title is not None:
            assert title["title"] not in blocks, f"{page.name}: two blocks titled {title['title']}"
            blocks[title["title"]] = "".join(line[indent:] + "\n" for line in lines[start:position])
        position += 1
    return blocks


@pytest.fixture
def recipe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """install(page) writes the page's titled blocks under tmp_path/recipe, makes its packages
    importable and returns the Hydra override that adds its conf/ folder. Afterwards the
    packages leave sys.modules and their classes the registries."""
    root = tmp_path / "recipe"
    packages: set[str] = set()
    for registry in REGISTRIES.values():
        registry.names()  # built-ins and entry points in first, so the copy holds them
        monkeypatch.setattr(registry, "_entries", dict(registry._entries))

    def install(page: str) -> list[str]:
        blocks = titled_blocks(RECIPES / page)
        assert set(blocks) == TITLES[page], f"{page}: titled blocks {sorted(blocks)}"
        for title, code in blocks.items():
            path = root / title
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(code)
            if path.suffix == ".py":
                packages.add(Path(title).parts[0])
        assert not packages & {name.split(".")[0] for name in sys.modules}, "leaked package"
        monkeypatch.syspath_prepend(str(root))
        return [f"hydra.searchpath=['file://{root / 'conf'}']"]

    yield install
    for name in list(sys.modules):
        if name.split(".")[0] in packages:
            del sys.modules[name]


def _two_scene_config(overrides: list[str], scenes: list[dict]):
    """The composed config, its stream the `dataset` config twice with each scene's changes."""
    cfg = compose_config("train", TINY_RUN + overrides)
    with open_dict(cfg):
        cfg.stream.scenes = [OmegaConf.merge(cfg.dataset, changes) for changes in scenes]
    return cfg


TOY_SCENES = [{"seed": 0, "environment": "env0"}, {"seed": 1, "environment": "env1"}]


def test_every_recipe_is_linked_from_the_index():
    index = (RECIPES / "index.md").read_text()
    for page in TITLES:
        assert f"]({page})" in index, page


def test_buffer_recipe_keeps_the_newest_samples_of_each_environment(recipe, tmp_path: Path):
    overrides = recipe("buffer.md")
    cfg = _two_scene_config(
        overrides
        + TOY_SCENE
        + ["strategy=general", "buffer=env_balanced_fifo", "buffer.capacity=4"],
        TOY_SCENES,
    )
    run_adaptation(cfg, tmp_path / "run")
    assert REGISTRIES["buffers"].target_of("env_balanced_fifo") == (
        "my_buffers.env_balanced_fifo.EnvBalancedFifoBuffer"
    )
    state, progress = load_run_state(tmp_path / "run" / "state")
    assert len(progress.completed_scenes) == 2
    buffer_state = state["buffer"]
    assert buffer_state["policy"] == "EnvBalancedFifoBuffer"
    # Four online triplets per scene: keys 0-3 of env0, then 4-7 of env1; with room for four,
    # each environment ends with its two newest.
    kept = [(int(key), env) for key, env, *_ in buffer_state["entries"]]
    assert kept == [(2, "env0"), (3, "env0"), (6, "env1"), (7, "env1")]
    restored = instantiate(cfg.buffer)
    restored.load_state_dict(buffer_state)
    assert len(restored) == 4 and restored.environments() == ["env0", "env1"]
    assert restored.sample(1, environment="env1")[0].environment == "env1"


def _write_frame_list(folder: Path, seed: int, unreadable: int | None = None) -> ToyScene:
    """A toy scene's frames as PNG files, its list file `<folder>/<folder name>.txt` and its
    poses (KITTI format); frame `unreadable` is bytes that are no image."""
    toy = ToyScene(num_frames=FRAMES, height=HEIGHT, width=WIDTH, seed=seed)
    (folder / "images").mkdir(parents=True)
    lines = []
    for index in range(len(toy)):
        name = f"images/{index:06d}.png"
        if index == unreadable:
            (folder / name).write_bytes(b"not an image")
        else:
            rgb = (toy[index].image.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
            assert cv2.imwrite(str(folder / name), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        lines.append(f"{toy.times_s[index]:.6f} {toy.speeds_mps[index]:.6f} {name}\n")
    (folder / f"{folder.name}.txt").write_text("".join(lines))
    np.savetxt(folder / "poses.txt", toy.ground_truth_T_world_cam[:, :3, :].reshape(-1, 12))
    return toy


def test_dataset_recipe_deploys_scenes_from_images_on_disk(recipe, tmp_path: Path):
    overrides = recipe("dataset.md")
    toys = [
        _write_frame_list(tmp_path / "street_a", seed=0),
        _write_frame_list(tmp_path / "street_b", seed=1, unreadable=FRAMES - 1),
    ]
    K = toys[0].K
    cfg = _two_scene_config(
        overrides
        + ["dataset=frame_list", "strategy=expert", "dataset.poses=poses.txt"]
        + [f"dataset.height={HEIGHT}", f"dataset.width={WIDTH}"]
        + [f"dataset.fx={K[0, 0]}", f"dataset.fy={K[1, 1]}"]
        + [f"dataset.cx={K[0, 2]}", f"dataset.cy={K[1, 2]}"],
        [
            {"list_file": str(tmp_path / "street_a" / "street_a.txt"), "environment": "env0"},
            {"list_file": str(tmp_path / "street_b" / "street_b.txt"), "environment": "env1"},
        ],
    )
    scene = instantiate(cfg.stream.scenes[0])
    frame = scene[2]
    assert isinstance(frame, Frame) and len(scene) == FRAMES and scene.scene_name == "street_a"
    assert torch.allclose(frame.image, toys[0][2].image, atol=0.51 / 255)
    assert torch.allclose(frame.K, toys[0][2].K) and frame.index == 2
    with pytest.raises(CorruptImageError, match="000005.png"):
        instantiate(cfg.stream.scenes[1])[FRAMES - 1]

    summary = json.loads(run_adaptation(cfg, tmp_path / "run").read_text())
    names = [row["scene"] for row in summary["scenes"]]
    assert names == ["00_env0_street_a", "01_env1_street_b"]
    folders = [tmp_path / "run" / "scenes" / name for name in names]
    metrics = [json.loads((folder / "metrics.json").read_text()) for folder in folders]
    assert metrics[0]["frames_used"] == FRAMES and metrics[0]["frames_unreadable"] == 0
    assert metrics[0]["ate_m"] is not None and metrics[0]["ate_m"] >= 0
    gt = toys[0].ground_truth_T_world_cam
    written = read_kitti_poses(folders[0] / "ground_truth.txt")
    assert np.allclose(written, np.linalg.inv(gt[0]) @ gt, atol=1e-5)
    assert metrics[1]["frames_unreadable"] == 1
    assert metrics[1]["unreadable_frame_indices"] == [FRAMES - 1]
    used = (folders[1] / "frame_indices.txt").read_text().split()
    assert used == [str(i) for i in range(FRAMES - 1)]


def _frame(index: int) -> Frame:
    return Frame(torch.zeros(3, 2, 2), torch.eye(3), 0.1 * index, 5.0, index)


def _step(rng: np.random.Generator) -> np.ndarray:
    step = np.eye(4)
    step[:3, 3] = rng.normal([0.0, 0.0, 0.5], 0.1)
    return step


def test_slam_backend_recipe_smooths_and_writes_its_outputs(recipe, tmp_path: Path):
    overrides = recipe("slam_backend.md")
    cfg = _two_scene_config(
        overrides + TOY_SCENE + ["strategy=fixed", "slam=smoothed_odometry", "slam.alpha=0.5"],
        TOY_SCENES,
    )
    summary = json.loads(run_adaptation(cfg, tmp_path / "run").read_text())
    for row in summary["scenes"]:
        folder = tmp_path / "run" / "scenes" / row["scene"]
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["smoothing_alpha"] == 0.5 and metrics["smoothing_mean_change_m"] > 0
        assert metrics["ate_m"] != metrics["ate_m_odometry"]
        steps = list(csv.DictReader((folder / "smoothing.csv").read_text().splitlines()))
        used = (folder / "frame_indices.txt").read_text().split()
        assert [r["frame_index"] for r in steps] == used[1:] and len(used) == FRAMES

    # In-scene checkpoints: a backend restored from a state continues the scene identically.
    rng = np.random.default_rng(0)
    steps = [None] + [_step(rng) for _ in range(5)]
    original = instantiate(cfg.slam)
    for index in range(3):
        original.add_frame(_frame(index), steps[index])
    saved = io.BytesIO()
    torch.save(original.state_dict(), saved)
    saved.seek(0)
    state = torch.load(saved, weights_only=True)
    restored = instantiate(cfg.slam)
    restored.reset()
    restored.load_state_dict(state)
    for index in range(3, 6):
        original.add_frame(_frame(index), steps[index])
        restored.add_frame(_frame(index), steps[index])
    for ours, theirs in zip(original.trajectory(), restored.trajectory(), strict=True):
        assert np.array_equal(ours, theirs)
    assert np.array_equal(original.odometry_trajectory()[1], restored.odometry_trajectory()[1])
    other = instantiate(cfg.slam, alpha=0.9)
    with pytest.raises(ValueError, match="alpha"):
        other.load_state_dict(state)


def test_strategy_recipe_adapts_and_fills_its_buffer(recipe, tmp_path: Path):
    overrides = recipe("strategy.md")
    cfg = _two_scene_config(overrides + TOY_SCENE + ["strategy=my_replay"], TOY_SCENES)
    run_adaptation(cfg, tmp_path / "run")
    assert REGISTRIES["strategies"].target_of("my_replay") == (
        "my_strategies.my_replay.MyReplayStrategy"
    )
    state, progress = load_run_state(tmp_path / "run" / "state")
    assert state["strategy"] == "MyReplayStrategy" and list(state["learners"]) == ["network"]
    assert state["seen_environments"] == ["env0", "env1"]
    assert [env for _, env, *_ in state["buffer"]["entries"]] == ["env0"] * 4 + ["env1"] * 4
    assert len(progress.completed_scenes) == 2


def test_addon_recipe_pulls_towards_its_anchor_and_saves_it(recipe, tmp_path: Path):
    overrides = recipe("addon.md")
    addon = ["strategy=dual", "+addon@strategy.addons.generalizer.l2_anchor=l2_anchor"]
    cfg = _two_scene_config(overrides + TOY_SCENE + addon, TOY_SCENES)
    run_adaptation(cfg, tmp_path / "run")
    state, progress = load_run_state(tmp_path / "run" / "state")
    anchor = state["addons"]["generalizer"]["l2_anchor"]["anchor"]
    generalizer = state["learners"]["generalizer"]["weights"]
    assert anchor and len(progress.completed_scenes) == 2
    moved = [not torch.equal(value, generalizer[name]) for name, value in anchor.items()]
    assert any(moved)  # the generalizer adapted away from the anchor it keeps
