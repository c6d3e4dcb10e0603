"""The authors' CL-SLAM release layout, built by their own network code (read in place from
../shared/reference): their files import into our networks with the same outputs, and our
export loads through their own ``load_model``."""

import pytest
import torch
from tests.testing import authors_clslam
from tests.testing.weights import randomise

from continual_slam.networks import DepthNet, PoseNet, load_clslam_weights, save_clslam_weights


@pytest.fixture(scope="module")
def images():
    torch.manual_seed(11)
    return torch.rand(2, 3, 64, 192), torch.rand(2, 3, 64, 192)


def _assert_close_outputs(ours_depth, ours_pose, theirs, images):
    # Only the summation order differs (their pose decoder averages W, then H).
    earlier, later = images
    disparities, (axis_angle, translation) = theirs
    for ours, expected in zip(ours_depth(later).disparities, disparities, strict=True):
        torch.testing.assert_close(ours, expected, rtol=1e-6, atol=1e-9)
    pose = ours_pose(earlier, later)
    torch.testing.assert_close(pose.axis_angle, axis_angle, rtol=1e-6, atol=1e-9)
    torch.testing.assert_close(pose.translation, translation, rtol=1e-6, atol=1e-9)


@torch.no_grad()
def test_release_saved_by_the_authors_code_imports(tmp_path, images):
    torch.manual_seed(12)
    models = {name: randomise(m) for name, m in authors_clslam.build_models().items()}
    assert models["pose_decoder"].pose_2.weight.shape == (12, 256, 1, 1)
    folder = authors_clslam.save_like_save_model(models, tmp_path / "release", 192, 640)
    depth_net, pose_net = DepthNet().eval(), PoseNet().eval()
    load_clslam_weights(folder, depth_net, pose_net)
    theirs = authors_clslam.predict(models, *images)
    _assert_close_outputs(depth_net, pose_net, theirs, images)


@torch.no_grad()
def test_export_loads_in_the_authors_load_model(tmp_path, images):
    torch.manual_seed(13)
    depth_net, pose_net = randomise(DepthNet()), randomise(PoseNet())
    folder = tmp_path / "export"
    save_clslam_weights(folder, depth_net, pose_net)
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"{name}.pth" for name in authors_clslam.MODEL_NAMES
    )
    models = authors_clslam.build_models()
    authors_clslam.load_with_load_model(models, folder)
    for model in models.values():
        model.eval()
    theirs = authors_clslam.predict(models, *images)
    _assert_close_outputs(depth_net, pose_net, theirs, images)
    pose_2 = models["pose_decoder"].pose_2
    assert torch.equal(pose_2.weight[6:], torch.zeros_like(pose_2.weight[6:]))
    assert torch.equal(pose_2.bias[6:], torch.zeros_like(pose_2.bias[6:]))


def test_six_channel_pose_decoder_is_refused_with_the_reason(tmp_path):
    torch.manual_seed(14)
    folder = tmp_path / "release"
    save_clslam_weights(folder, DepthNet(), PoseNet())
    pose_file = folder / "pose_decoder.pth"
    state = torch.load(pose_file, weights_only=True)
    state["pose_2.weight"], state["pose_2.bias"] = (
        state["pose_2.weight"][:6],
        state["pose_2.bias"][:6],
    )
    torch.save(state, pose_file)
    depth_net = DepthNet()
    before = {k: v.clone() for k, v in depth_net.state_dict().items()}
    with pytest.raises(ValueError, match=r"pose_decoder\.pth: pose_2\.weight has shape \(6, 256"):
        load_clslam_weights(folder, depth_net, PoseNet())
    assert all(torch.equal(before[k], v) for k, v in depth_net.state_dict().items())
