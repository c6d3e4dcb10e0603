"""The live session against the batch job: the same frames give the same files."""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
from pathlib import Path

import cv2
import lightning as L
import numpy as np
import pytest
import torch

from continual_slam.adaptation.options import AdaptationOptions, AsynchronousOptions
from continual_slam.buffers import UnboundedBuffer
from continual_slam.data.folder import FolderScene
from continual_slam.data.toy import ToyScene
from continual_slam.deploy.session import ContinualSLAM
from continual_slam.deploy.stream import Deployment, cpu_trainer, run_stream
from continual_slam.errors import ConfigError
from continual_slam.losses import SelfSupervisedLoss
from continual_slam.networks import DepthNet, PoseNet
from continual_slam.slam import OdometryBackend
from continual_slam.strategies import DualNetworkStrategy, ExpertStrategy

HEIGHT, WIDTH, FRAMES = 32, 64, 5


def _write_folder_scene(root: Path, seed: int, environment: str) -> FolderScene:
    """A toy scene as a folder of PNGs (the layout of `dataset=folder`), read back."""
    toy = ToyScene(num_frames=FRAMES, height=HEIGHT, width=WIDTH, seed=seed)
    (root / "images").mkdir(parents=True)
    times_s, speeds_mps = [], []
    for index in range(FRAMES):
        frame = toy[index]
        rgb = (frame.image.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        cv2.imwrite(str(root / "images" / f"{index:06d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        times_s.append(frame.timestamp_s)
        speeds_mps.append(frame.speed_mps)
    K = toy[0].K.numpy()
    (root / "intrinsics.yaml").write_text(
        f"fx: {K[0, 0]}\nfy: {K[1, 1]}\ncx: {K[0, 2]}\ncy: {K[1, 2]}\n"
    )
    (root / "times.txt").write_text("".join(f"{t!r}\n" for t in times_s))
    (root / "speed.csv").write_text(
        "".join(f"{t!r},{v!r}\n" for t, v in zip(times_s, speeds_mps, strict=True))
    )
    return FolderScene(
        root=str(root), height=HEIGHT, width=WIDTH, environment=environment, scene_name=root.name
    )


def _deployment(strategy_cls, output_dir: Path, options: AdaptationOptions) -> Deployment:
    L.seed_everything(0, workers=True)
    strategy = strategy_cls(
        depth_net=DepthNet(),
        pose_net=PoseNet(),
        optimizer=functools.partial(torch.optim.Adam, lr=1e-4, foreach=True),
        buffer=UnboundedBuffer(seed=0) if strategy_cls.uses_replay else None,
    )
    return Deployment(
        strategy,
        SelfSupervisedLoss(automask=False),
        OdometryBackend(),
        options,
        trainer=cpu_trainer(output_dir, [], progress_bar=False),
        figures=False,
    )


def _files(run_dir: Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(run_dir)): path.read_bytes()
        for path in sorted((run_dir / "scenes").rglob("*.txt"))
    }


SYNCHRONOUS = AdaptationOptions(update_cycles=1)  # the step is the same code at any count
LAG_ONE = AdaptationOptions(
    update_cycles=2,
    asynchronous=AsynchronousOptions(enabled=True, max_lag_frames=1, realtime=False),
)


@pytest.mark.parametrize(
    "strategy_cls, options",
    [(DualNetworkStrategy, SYNCHRONOUS), (ExpertStrategy, SYNCHRONOUS), (ExpertStrategy, LAG_ONE)],
    ids=["dual", "expert", "expert-async-lag1"],
)
def test_frames_fed_through_step_give_the_batch_jobs_files(tmp_path, strategy_cls, options):
    scenes = [
        _write_folder_scene(tmp_path / "data" / f"cam_{s}", seed=s, environment=f"env{s}")
        for s in (0, 1)
    ]
    batch_dir, live_dir = tmp_path / "batch", tmp_path / "live"
    run_stream(_deployment(strategy_cls, batch_dir, options), scenes, batch_dir)

    session = ContinualSLAM(_deployment(strategy_cls, live_dir, options), live_dir)
    for scene in scenes:
        # the PNGs are written at the networks' size: the scene's K is the native one
        session.start_scene(
            scene.environment, scene.K.numpy(), (HEIGHT, WIDTH), name=scene.scene_name
        )
        for index, path in enumerate(scene.image_paths):
            rgb = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
            result = session.step(rgb, scene.times_s[index], scene.speeds_mps[index])
            assert result.frame_index == index and result.used
            assert result.T_world_cam.shape == (4, 4)
            assert not result.loop_closed  # odometry only
            if not options.asynchronous.enabled:  # behind the camera, updates come later
                assert result.adapted == (index >= 2)  # a triplet from the third frame on
                if result.adapted:  # the depth of the triplet's target, frame t-1
                    assert result.depth_frame_index == index - 1
                    assert result.depth_m.shape == (HEIGHT, WIDTH) and (result.depth_m > 0).all()
                else:
                    assert result.depth_m is None
        session.end_scene()
    session.close()

    assert _files(live_dir) == _files(batch_dir)
    assert len(_files(batch_dir)) == 2 * 2  # trajectory and frame indices of each scene
    live = json.loads((live_dir / "summary.json").read_text())
    live_rows = live["scenes"]
    batch_rows = json.loads((batch_dir / "summary.json").read_text())["scenes"]
    assert [r["scene"] for r in live_rows] == [r["scene"] for r in batch_rows]
    # the session is one call: its time is every scene's, not the last one's
    assert live["compute_seconds"] == pytest.approx(sum(r["wall_seconds"] for r in live_rows))
    assert [call["seconds"] for call in live["calls"]] == [live["compute_seconds"]]


def test_bad_images_are_refused_or_skipped_and_counted(tmp_path):
    scene = _write_folder_scene(tmp_path / "data" / "cam", seed=0, environment="env0")
    session = ContinualSLAM(
        _deployment(ExpertStrategy, tmp_path / "run", SYNCHRONOUS), tmp_path / "run"
    )
    session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH))
    rgb = cv2.cvtColor(cv2.imread(str(scene.image_paths[0])), cv2.COLOR_BGR2RGB)
    with pytest.raises(ValueError, match="uint8 RGB"):
        session.step(rgb.astype(np.float32), 0.0, 1.0)
    assert session.step(rgb, 0.0, 8.0).used
    wrong_size = session.step(np.zeros((HEIGHT + 1, WIDTH, 3), np.uint8), 0.1, 8.0)
    assert not wrong_size.used and wrong_size.skip_reason == "unreadable"
    late = session.step(rgb, 0.0, 8.0)  # not after the last admitted frame's time
    assert not late.used and late.skip_reason == "bad_timestamp"
    metrics = session.end_scene()
    session.close()
    assert metrics["frames_unreadable"] == 1 and metrics["frames_bad_timestamp"] == 1
    assert metrics["frames_total"] == 3
    rows = list(
        csv.DictReader((tmp_path / "run" / "scenes" / "00_env0_live_00" / "frames.csv").open())
    )
    assert [row["timestamp_s"] for row in rows] == ["0.0", "0.1", "0.0"]  # the wrong-size one too


def test_close_is_final_and_a_second_close_does_nothing(tmp_path, capsys):
    scene = _write_folder_scene(tmp_path / "data" / "cam", seed=0, environment="env0")
    session = ContinualSLAM(
        _deployment(ExpertStrategy, tmp_path / "run", SYNCHRONOUS), tmp_path / "run"
    )
    session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH))
    rgb = cv2.cvtColor(cv2.imread(str(scene.image_paths[0])), cv2.COLOR_BGR2RGB)
    session.step(rgb, 0.0, 8.0)
    session.close()  # ends the scene and prints the table
    assert "live_00" in capsys.readouterr().out
    files = {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()}
    for later in (
        lambda: session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH)),
        lambda: session.step(rgb, 0.1, 8.0),
        session.end_scene,
    ):
        with pytest.raises(RuntimeError, match="is closed"):
            later()
    session.close()
    assert capsys.readouterr().out == ""  # the second close prints nothing
    assert {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()} == files


class _FailsOnThirdFrame(ExpertStrategy):
    def after_frame(self, online) -> None:
        self.frames_seen = getattr(self, "frames_seen", 0) + 1
        if self.frames_seen == 3:
            raise RuntimeError("a strategy's error in the third adapted frame")


def test_the_loops_error_reaches_step_and_the_callers_grad_mode_is_its_own(tmp_path):
    """The Trainer's loop runs on the caller's thread: its error is raised by step(), the scene
    is then over (a new one can start), and the caller's grad mode stays the caller's."""
    scene = _write_folder_scene(tmp_path / "data" / "cam", seed=0, environment="env0")
    images = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in scene.image_paths]
    session = ContinualSLAM(
        _deployment(_FailsOnThirdFrame, tmp_path / "run", SYNCHRONOUS), tmp_path / "run"
    )
    with torch.no_grad():  # the loop still trains with gradients
        session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH))
        adapted = 0
        with pytest.raises(RuntimeError, match="third adapted frame"):
            for index, image in enumerate(images):
                adapted += session.step(image, scene.times_s[index], 8.0).adapted
                assert not torch.is_grad_enabled()
        assert adapted == 2
    with pytest.raises(RuntimeError, match="no scene is running"):
        session.step(images[0], 0.0, 8.0)
    session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH))
    assert session.step(images[0], 0.0, 8.0).used
    session.close()


def test_a_session_from_the_config_writes_a_run_folder_and_continues_it(tmp_path):
    overrides = [
        "stream=single",
        "logger=none",
        "adaptation.update_cycles=2",
        "outputs.figures=false",
    ]
    scene = _write_folder_scene(tmp_path / "data" / "cam", seed=0, environment="env0")
    images = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in scene.image_paths]
    for expected_scenes in (1, 2):  # the second session continues the first one's state
        session = ContinualSLAM.from_config(overrides, output_dir=tmp_path / "run")
        session.start_scene("env0", scene.K.numpy(), (HEIGHT, WIDTH))
        for index, image in enumerate(images[:4]):
            session.step(image, scene.times_s[index], scene.speeds_mps[index])
        session.close()  # ends the running scene
        summary = json.loads((tmp_path / "run" / "summary.json").read_text())["scenes"]
        assert [row["frames_total"] for row in summary] == [4] * expected_scenes
    assert [row["scene"] for row in summary] == ["00_env0_live_00", "01_env0_live_01"]
    # other result-changing settings are refused by name; the unused stream is not counted
    with pytest.raises(ValueError, match=r"adaptation\.update_cycles \(2 there, 3 now\)"):
        ContinualSLAM.from_config(
            [*overrides, "adaptation.update_cycles=3"], output_dir=tmp_path / "run"
        )
    ContinualSLAM.from_config(
        [*overrides, "dataset.num_frames=3"], output_dir=tmp_path / "run"
    ).close()


def test_a_session_refuses_in_scene_checkpoints_before_building_anything(tmp_path):
    overrides = ["stream=single", "logger=none", "adaptation.checkpoint_every_frames=5"]
    with pytest.raises(ConfigError, match="adaptation.checkpoint_every_frames: a live session"):
        ContinualSLAM.from_config(overrides, output_dir=tmp_path / "run")
    assert not (tmp_path / "run" / "state").exists()


# --- every option means the same in a session and in run_stream --------------------------------

#: a value other than the default for each option both paths read, as one run each tests it
ONE_CHANGED = {
    "update_cycles": 3,
    "min_distance_m": 1.0,
    "fast_path": False,
    "split_replay": True,
    "channels_last": True,
    "max_speed_mps": 5.0,
    "max_consecutive_faults": 1,
    "release_heap_after_scene": False,
    "autocast": "bfloat16",
    "adaptive_cycles.enabled": True,
    "adaptive_cycles.min_relative_decrease": 0.5,
    "adaptive_cycles.min_cycles": 2,
    "adaptive_cycles.learners": ["generalizer"],
    # the one deterministic asynchronous setting: one frame of lag, frames not paced
    "asynchronous.enabled": True,
    "asynchronous.max_lag_frames": 1,
}
#: options a run of both paths cannot compare, and why
NOT_COMPARED = {
    "checkpoint_every_frames": "refused by a session (it cannot replay a scene's frames)",
    "num_workers": "DataLoader workers: a session's frames come from its caller",
    "mmap_threshold_bytes": "process-wide, set by the same apply_memory_options in both paths "
    "(set here it would stay for the rest of the test process)",
    "asynchronous.realtime": "paces frames by their timestamps: which triplets the worker "
    "adapts on depends on timing, in either path",
    "freeze_encoders": "read where a config builds the strategy, before either path runs",
    "loss_scales": "read where a config builds the loss, before either path runs",
    "automask": "read where a config builds the loss, before either path runs",
    "optimizer": "read where a config builds the strategy, before either path runs",
}
#: what the options above need beside them
COMPANIONS = {
    "adaptive_cycles.min_relative_decrease": {"adaptive_cycles.enabled": True},
    "adaptive_cycles.min_cycles": {"adaptive_cycles.enabled": True},
    "adaptive_cycles.learners": {"adaptive_cycles.enabled": True},
    "asynchronous.enabled": {"asynchronous.realtime": False, "asynchronous.max_lag_frames": 1},
    "asynchronous.max_lag_frames": {"asynchronous.enabled": True, "asynchronous.realtime": False},
}


def _option_names(cls, prefix: str = "") -> list[str]:
    names = []
    for option in dataclasses.fields(cls):
        if dataclasses.is_dataclass(option.default_factory):
            names += _option_names(option.default_factory, f"{prefix}{option.name}.")
        else:
            names.append(f"{prefix}{option.name}")
    return names


def _with(options: AdaptationOptions, changes: dict) -> AdaptationOptions:
    nested: dict[str, dict] = {}
    flat = {}
    for name, value in changes.items():
        group, _, key = name.rpartition(".")
        if group:
            nested.setdefault(group, {})[key] = value
        else:
            flat[name] = value
    for group, values in nested.items():
        flat[group] = dataclasses.replace(getattr(options, group), **values)
    return dataclasses.replace(options, **flat)


def test_every_option_is_compared_or_says_why_not():
    assert not set(ONE_CHANGED) & set(NOT_COMPARED)
    assert set(ONE_CHANGED) | set(NOT_COMPARED) == set(_option_names(AdaptationOptions))


@pytest.fixture(scope="module")
def one_scene(tmp_path_factory) -> FolderScene:
    return _write_folder_scene(tmp_path_factory.mktemp("data") / "cam", seed=0, environment="e")


@pytest.mark.slow  # one batch run and one session per option: about 4 min on 2 cores
@pytest.mark.parametrize("option", sorted(ONE_CHANGED))
def test_an_option_gives_the_same_files_in_a_session_and_in_run_stream(tmp_path, one_scene, option):
    options = _with(AdaptationOptions(update_cycles=2), {option: ONE_CHANGED[option]})
    options = _with(options, COMPANIONS.get(option, {}))
    assert options != AdaptationOptions(update_cycles=2)
    batch_dir, live_dir = tmp_path / "batch", tmp_path / "live"
    run_stream(_deployment(DualNetworkStrategy, batch_dir, options), [one_scene], batch_dir)
    session = ContinualSLAM(_deployment(DualNetworkStrategy, live_dir, options), live_dir)
    session.start_scene(
        one_scene.environment, one_scene.K.numpy(), (HEIGHT, WIDTH), name=one_scene.scene_name
    )
    for index, path in enumerate(one_scene.image_paths):
        rgb = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        session.step(rgb, one_scene.times_s[index], one_scene.speeds_mps[index])
    session.close()
    assert _files(live_dir) == _files(batch_dir) and len(_files(batch_dir)) == 2
    live, batch = (
        json.loads((d / "scenes" / "00_e_cam" / "metrics.json").read_text())
        for d in (live_dir, batch_dir)
    )
    timed = {k for k in batch if "seconds" in k or k.startswith("pose_latency")}
    timed.add("speed_source")  # the session's speeds are step() arguments, the batch's a file
    differing = {k for k in batch.keys() | live.keys() if live.get(k) != batch.get(k)} - timed
    assert not differing, {k: (live.get(k), batch.get(k)) for k in differing}
