"""frames.csv and diagnostics.png: one row per incoming frame, written from the online loop."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import replace
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import torch
from lightning.pytorch.loggers import CSVLogger, WandbLogger
from PIL import Image
from tests.testing.engine import make_strategy, run_scene, tiny_scene

from continual_slam.data.files import CorruptImageError
from continual_slam.deploy.outputs import (
    log_frame_diagnostics,
    write_frame_diagnostics,
    write_scene_outputs,
)
from continual_slam.evaluation.depth_metrics import score_depth
from continual_slam.evaluation.frame_diagnostics import (
    CycleLosses,
    FrameRecord,
    plot_frame_diagnostics,
    step_motion,
    with_ground_truth_steps,
    write_frames_csv,
)
from continual_slam.evaluation.trajectory_io import read_kitti_poses

# one pytest-xdist worker runs the whole module: its module fixture runs a scene, once
pytestmark = pytest.mark.xdist_group("test_frame_diagnostics")


class SceneWithKnownSkips:
    """An 8-frame toy scene whose frame 2 cannot be decoded, frame 4 repeats frame 3's
    timestamp, frame 5 comes 1 ms after frame 3 (under the min-distance) and frame 6 has a NaN
    pixel: frames 0, 1, 3, 7 are used, and 3 and 7 adapted on (triplets 0-1-3 and 1-3-7)."""

    SKIPS = {2: "unreadable", 4: "bad_timestamp", 5: "min_distance", 6: "bad_image"}
    USED = [0, 1, 3, 7]
    ADAPTED = [3, 7]

    def __init__(self) -> None:
        self.scene = tiny_scene(num_frames=8)
        self.scene_name, self.environment = self.scene.scene_name, self.scene.environment
        self.ground_truth_T_world_cam = self.scene.ground_truth_T_world_cam

    def __len__(self) -> int:
        return len(self.scene)

    def __getitem__(self, index: int):
        frame = self.scene[index]
        if index == 2:
            raise CorruptImageError("cannot decode image frame_000002.png")
        if index == 4:
            return replace(frame, timestamp_s=self.scene[3].timestamp_s)
        if index == 5:
            return replace(frame, timestamp_s=self.scene[3].timestamp_s + 1e-3)
        if index == 6:
            image = frame.image.clone()
            image[0, 0, 0] = float("nan")
            return replace(frame, image=image)
        return frame


def _read_csv(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


@pytest.fixture(scope="module")
def dual_run(tmp_path_factory):
    """The dual strategy over the scene with known skips, its outputs written as the job does."""
    folder = tmp_path_factory.mktemp("dual")
    scene = SceneWithKnownSkips()
    logger = CSVLogger(folder / "logs", name="csv")
    module = run_scene(
        make_strategy("dual"), scene, update_cycles=2, min_distance_m=0.2, loggers=[logger]
    )
    logger.save()  # what a Trainer does at the end of its fit
    write_scene_outputs(folder, module, scene, wall_s=0.0)
    columns, rows = write_frame_diagnostics(folder, module, scene)
    return folder, module, scene, columns, rows, Path(logger.log_dir)


def test_one_row_per_incoming_frame_with_its_skip_reason(dual_run):
    folder, module, *_ = dual_run
    rows = _read_csv(folder / "frames.csv")
    assert [int(r["frame_index"]) for r in rows] == list(range(8))
    reasons = {int(r["frame_index"]): r["skip_reason"] for r in rows if r["used"] == "0"}
    assert reasons == SceneWithKnownSkips.SKIPS
    assert [int(r["frame_index"]) for r in rows if r["used"] == "1"] == SceneWithKnownSkips.USED
    assert all(r["skip_reason"] == "" for r in rows if r["used"] == "1")
    assert len(rows) == module.frames_total
    unreadable = rows[2]
    assert all(
        unreadable[c] == "" for c in unreadable if c not in ("frame_index", "used", "skip_reason")
    )
    assert unreadable["skip_reason"] == "unreadable"


def test_dual_has_losses_of_both_learners_on_adapted_frames_only(dual_run):
    folder, *_ = dual_run
    rows = _read_csv(folder / "frames.csv")
    loss_columns = [c for c in rows[0] if "_loss_" in c]
    assert loss_columns == [
        f"{learner}_loss_{cycle}_cycle"
        for learner in ("generalizer", "expert")
        for cycle in ("first", "last")
    ]
    for row in rows:
        adapted = int(row["frame_index"]) in SceneWithKnownSkips.ADAPTED
        for column in loss_columns + ["median_depth_m"]:
            assert (row[column] != "") == adapted, (row["frame_index"], column)
            if adapted:
                assert math.isfinite(float(row[column])) and float(row[column]) > 0
    # two cycles of Adam moved the weights: the last cycle's loss is not the first's
    assert any(row["expert_loss_first_cycle"] != row["expert_loss_last_cycle"] for row in rows)
    for learner in ("generalizer", "expert"):  # fixed c: every adapted frame took its 2 steps
        steps = [row[f"{learner}_update_steps"] for row in rows]
        assert steps == [
            "2" if int(r["frame_index"]) in SceneWithKnownSkips.ADAPTED else "" for r in rows
        ]


def test_step_length_is_the_written_trajectorys_and_ground_truth_is_beside_it(dual_run):
    folder, _, scene, *_ = dual_run
    rows = [r for r in _read_csv(folder / "frames.csv") if r["used"] == "1"]
    poses = read_kitti_poses(folder / "trajectory.txt")
    assert len(poses) == len(rows) == 4
    steps_m = [np.linalg.norm((np.linalg.inv(poses[k - 1]) @ poses[k])[:3, 3]) for k in (1, 2, 3)]
    assert rows[0]["step_translation_m"] == rows[0]["gt_step_translation_m"] == ""
    assert [float(r["step_translation_m"]) for r in rows[1:]] == pytest.approx(steps_m, rel=1e-6)
    gt = scene.ground_truth_T_world_cam
    gt_steps_m = [np.linalg.norm(gt[b, :3, 3] - gt[a, :3, 3]) for a, b in ((0, 1), (1, 3), (3, 7))]
    assert [float(r["gt_step_translation_m"]) for r in rows[1:]] == pytest.approx(gt_steps_m)
    assert (
        float(rows[3]["driven_m"]) > float(rows[1]["driven_m"]) > 0
    )  # 7: carried over 5, 6 and float(rows[2]["step_seconds"]) > 0


def test_diagnostics_png_is_an_image(dual_run):
    folder, *_ = dual_run
    with Image.open(folder / "diagnostics.png") as image:
        image.verify()
        assert image.format == "PNG" and image.size[0] >= 400 and image.size[1] >= 400


def test_per_frame_scalars_reach_a_csv_logger(dual_run):
    folder, _, _, columns, rows, log_dir = dual_run
    logged = _read_csv(log_dir / "metrics.csv")
    column = columns.index("expert_loss_first_cycle")
    expected = sorted(row[column] for row in rows if row[column] is not None)
    key = "adapt/expert/loss_first_cycle"
    assert sorted(float(r[key]) for r in logged if r.get(key)) == pytest.approx(expected)
    assert any(r.get("adapt/step_translation_m") for r in logged)


def test_the_wandb_logger_gets_the_table_and_the_image(dual_run, tmp_path):
    folder, _, _, columns, rows, _ = dual_run
    wandb = mock.create_autospec(WandbLogger, instance=True)
    log_frame_diagnostics([wandb, CSVLogger(tmp_path)], folder, columns, rows, step=8)
    table = wandb.log_table.call_args.kwargs
    assert table["key"] == f"scene/{folder.name}/frames"
    assert table["columns"] == columns and table["data"] == rows and len(rows) == 8
    image = wandb.log_image.call_args.kwargs
    assert image["images"] == [str(folder / "diagnostics.png")]


def test_fixed_has_no_loss_columns(tmp_path):
    scene = tiny_scene(num_frames=4)
    module = run_scene(make_strategy("fixed"), scene, min_distance_m=0.0)
    write_frame_diagnostics(tmp_path, module, scene)
    rows = _read_csv(tmp_path / "frames.csv")
    assert len(rows) == 4 and all(r["used"] == "1" for r in rows)
    assert not [c for c in rows[0] if "loss" in c]
    assert all(r["median_depth_m"] == "" for r in rows)  # no update cycle predicted a depth
    assert all(float(r["step_translation_m"]) > 0 for r in rows[1:])
    assert (tmp_path / "diagnostics.png").stat().st_size > 1000


def test_step_motion_of_a_known_transform():
    angle = math.radians(30.0)
    T = np.eye(4)
    T[:3, :3] = [
        [math.cos(angle), 0, math.sin(angle)],
        [0, 1, 0],
        [-math.sin(angle), 0, math.cos(angle)],
    ]
    T[:3, 3] = [3.0, 0.0, 4.0]
    assert step_motion(T) == pytest.approx((5.0, 30.0))


def test_ground_truth_steps_span_skipped_frames():
    gt = np.tile(np.eye(4), (3, 1, 1))
    gt[:, 2, 3] = [0.0, 1.0, 3.0]
    records = [FrameRecord(0), FrameRecord(1, skip_reason="min_distance"), FrameRecord(2)]
    filled = with_ground_truth_steps(records, gt)
    assert [r.gt_step_translation_m for r in filled] == [None, None, pytest.approx(3.0)]
    assert records[2].gt_step_translation_m is None  # the input is not changed


def test_a_record_round_trips_through_a_weights_only_checkpoint():
    record = FrameRecord(3, None, 0.3, 7.5, 0.8, 0.79, 1.2, 9.5, {"expert": CycleLosses(0.2, 0.1)})
    record.depth_score = score_depth(np.full((2, 2), 2.0), np.full((2, 2), 4.0))
    buffer = io.BytesIO()
    torch.save([record.to_dict()], buffer)
    buffer.seek(0)
    assert FrameRecord.from_dict(torch.load(buffer, weights_only=True)[0]) == record


def test_empty_cells_and_full_precision(tmp_path):
    records = [
        FrameRecord(0, timestamp_s=0.1, speed_mps=1 / 3, driven_m=0.0),
        FrameRecord(1, "min_distance", timestamp_s=0.2, speed_mps=0.0),
    ]
    write_frames_csv(tmp_path / "frames.csv", records, ["network"])
    rows = _read_csv(tmp_path / "frames.csv")
    assert float(rows[0]["speed_mps"]) == 1 / 3
    assert rows[0]["network_loss_first_cycle"] == rows[1]["step_translation_m"] == ""
    plot_frame_diagnostics(tmp_path / "diagnostics.png", records, ["network"], "two frames")
    assert (tmp_path / "diagnostics.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "records, message",
    [
        ([FrameRecord(1), FrameRecord(1)], "frame indices must increase"),
        ([FrameRecord(0, skip_reason="too_dark")], "skip reason 'too_dark' is not one of"),
        (
            [FrameRecord(0, skip_reason="min_distance", step_translation_m=1.0)],
            "is skipped .min_distance. but has step_translation_m",
        ),
        (
            [FrameRecord(0, skip_reason="bad_image", losses={"expert": CycleLosses(1.0, 1.0)})],
            "is skipped .bad_image. but has losses",
        ),
        ([FrameRecord(0, losses={"teacher": CycleLosses(1.0, 1.0)})], r"losses of \['teacher'\]"),
    ],
)
def test_malformed_records_are_refused_naming_the_frame(tmp_path, records, message):
    with pytest.raises(ValueError, match=message):
        write_frames_csv(tmp_path / "frames.csv", records, ["expert"])
    with pytest.raises(ValueError, match="frame record"):
        plot_frame_diagnostics(tmp_path / "diagnostics.png", records, ["expert"], "bad")
    assert not (tmp_path / "frames.csv").exists()
    assert not (tmp_path / "diagnostics.png").exists()
