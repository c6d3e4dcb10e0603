"""In-scene checkpoints: a scene resumed from a checkpoint ends bit-identical."""

import io
from dataclasses import replace

import pytest
import torch
from tests.testing.engine import make_strategy, run_scene, tiny_scene
from tests.testing.state import assert_same_state

from continual_slam.registry import ADDONS
from continual_slam.slam import OdometryBackend

NUM_FRAMES = 9

# one pytest-xdist worker runs the module, so the resume cases of a strategy share its
# uninterrupted run
pytestmark = pytest.mark.xdist_group("test_scene_checkpoints")


class Killed(Exception):
    """Stands in for the process dying right after a checkpoint was written."""


def _round_trip(value):
    """Through torch.save / torch.load(weights_only=True), as the state folder does."""
    buffer = io.BytesIO()
    torch.save(value, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=True)


def _deploy(
    name,
    saved: list,
    kill_at: int | None = None,
    resume_from=None,
    slam=None,
    kept_at: tuple[int, ...] | None = None,
):
    """Run the scene with a checkpoint every 2 frames, appended to `saved` (round-tripped);
    kept_at: the frames whose checkpoints are kept (all when None: a round trip of a dual
    strategy's state costs about half a second)."""
    strategy = make_strategy(name, seed=3)
    resume = None
    if resume_from is not None:
        strategy_state, resume = resume_from
        strategy.load_state_dict(strategy_state)

    def on_checkpoint(module) -> None:
        if kept_at is None or module.frames_total in kept_at:
            saved.append(_round_trip((strategy.state_dict(), module.scene_checkpoint())))
        if module.frames_total == kill_at:
            raise Killed

    module = run_scene(
        strategy,
        tiny_scene(num_frames=NUM_FRAMES),
        update_cycles=2,
        min_distance_m=1.0,
        checkpoint_every=2,
        on_checkpoint=on_checkpoint,
        resume=resume,
        slam=slam,
    )
    return strategy, module


@pytest.fixture(scope="module")
def uninterrupted():
    """Per strategy name: the scene run through without a stop, with the checkpoints it wrote
    at the frames this module's cases resume from (read only)."""
    runs = {}

    def run(name: str):
        if name not in runs:
            saved: list = []
            runs[name] = (*_deploy(name, saved, kept_at=RESUMED_AT[name]), saved)
        return runs[name]

    return run


# every registered add-on on general's one network and on dual's generalizer (their in-scene
# state: scene sums, SI's pending step, the teacher, the scene's environment for MIR and DER)
# (general's: slow-marked, the same add-on code on another learner)
ADDON_CASES = [
    *(pytest.param(f"dual+generalizer.{addon}", 4, id=f"dual+{addon}") for addon in ADDONS.names()),
    *(
        pytest.param(f"general+network.{addon}", 6, marks=pytest.mark.slow, id=f"general+{addon}")
        for addon in ADDONS.names()
    ),
]


RESUME_CASES = [("dual", 2), ("dual", 6), ("ewc", 6), *ADDON_CASES]
#: per strategy name, the frames its cases resume from
RESUMED_AT: dict[str, tuple[int, ...]] = {}
for _name, _kill_at in (getattr(case, "values", case) for case in RESUME_CASES):
    RESUMED_AT[_name] = (*RESUMED_AT.get(_name, ()), _kill_at)


@pytest.mark.parametrize("name, kill_at", RESUME_CASES)
def test_a_scene_resumed_from_a_checkpoint_ends_bit_identical(uninterrupted, name, kill_at):
    reference, reference_module, checkpoints = uninterrupted(name)
    # a run killed right after its checkpoint at frame kill_at leaves that checkpoint (killed
    # runs: the next test, and with SIGKILL tests/cli/test_kill_and_resume.py)
    (checkpoint,) = [c for c in checkpoints if c[1]["next_frame"] == kill_at]
    resumed, resumed_module = _deploy(name, saved=[], resume_from=checkpoint)
    assert_same_state(reference.state_dict(), resumed.state_dict())
    reference_frames, reference_poses = reference_module.slam.trajectory()
    resumed_frames, resumed_poses = resumed_module.slam.trajectory()
    assert list(resumed_frames) == list(reference_frames)
    assert (resumed_poses == reference_poses).all()
    assert resumed_module.frames_total == NUM_FRAMES
    assert resumed_module.frames_used == reference_module.frames_used
    assert resumed_module.frames_used < NUM_FRAMES  # the gate skipped some: its state mattered
    # the per-frame records of the frames before the checkpoint came with it (wall times aside)
    assert len(resumed_module.frame_records) == NUM_FRAMES
    assert [replace(r, step_seconds=None) for r in resumed_module.frame_records] == [
        replace(r, step_seconds=None) for r in reference_module.frame_records
    ]


def test_a_checkpoint_of_another_scene_is_refused():
    saved: list = []
    with pytest.raises(Killed):
        _deploy("expert", saved, kill_at=4)
    strategy_state, module_state = saved[-1]
    module_state["scene"] = "another_scene"
    with pytest.raises(ValueError, match="another_scene"):
        _deploy("expert", saved=[], resume_from=(strategy_state, module_state))


def test_checkpoints_need_a_callback():
    with pytest.raises(ValueError, match="on_checkpoint"):
        run_scene(make_strategy("expert"), tiny_scene(), checkpoint_every=2, slam=OdometryBackend())
