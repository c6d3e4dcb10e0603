import torch
from tests.testing.engine import make_strategy, parameters_of, run_scene, tiny_scene


def test_offline_drives_with_fixed_weights_and_trains_on_the_buffer_after_the_scene():
    offline, fixed = make_strategy("offline", seed=3), make_strategy("fixed", seed=3)
    before = parameters_of(offline.learners["network"])
    a = run_scene(offline, tiny_scene(seed=1))
    b = run_scene(fixed, tiny_scene(seed=1))
    # during the scene nothing adapted: the same odometry as the never-adapting baseline
    assert torch.equal(
        torch.from_numpy(a.slam.trajectory()[1]), torch.from_numpy(b.slam.trajectory()[1])
    )
    assert len(offline.buffer) == 4  # every adapted-frame triplet was collected
    after = parameters_of(offline.learners["network"])
    assert any(not torch.equal(before[k], after[k]) for k in before), "no offline training happened"
