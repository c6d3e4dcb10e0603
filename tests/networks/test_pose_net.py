"""PoseNet and PoseDecoder: shapes, rigid transforms, small initial motion, frame order."""

import pytest
import torch

from continual_slam.geometry import pose_vector_to_transform
from continual_slam.networks import PoseDecoder, PoseNet, PoseOutput


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.fixture(scope="module")
def pose_net():
    torch.manual_seed(0)
    return PoseNet().eval()


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
@pytest.mark.parametrize("batch", [1, 3])
def test_output_shapes_and_rigid_transform(pose_net, size, batch):
    earlier, later = torch.rand(batch, 3, *size), torch.rand(batch, 3, *size)
    with torch.no_grad():
        out = pose_net(earlier, later)
    assert isinstance(out, PoseOutput)
    assert tuple(out.axis_angle.shape) == (batch, 3)
    assert tuple(out.translation.shape) == (batch, 3)
    T = out.T_later_earlier
    assert tuple(T.shape) == (batch, 4, 4)
    R = T[:, :3, :3]
    eye = torch.eye(3).expand(batch, 3, 3)
    torch.testing.assert_close(R @ R.transpose(1, 2), eye, atol=1e-6, rtol=0)
    torch.testing.assert_close(torch.linalg.det(R), torch.ones(batch), atol=1e-6, rtol=0)
    assert torch.equal(T[:, 3], torch.tensor([0.0, 0.0, 0.0, 1.0]).expand(batch, 4))
    torch.testing.assert_close(T, pose_vector_to_transform(out.axis_angle, out.translation))
    torch.testing.assert_close(T[:, :3, 3], out.translation)


def test_random_init_gives_small_motion_scaled_by_0_01(pose_net):
    raw = {}
    hook = pose_net.decoder.pose_2.register_forward_hook(lambda m, i, o: raw.update(out=o))
    try:
        with torch.no_grad():
            out = pose_net(torch.rand(2, 3, 37, 101), torch.rand(2, 3, 37, 101))
    finally:
        hook.remove()
    pooled = raw["out"].mean(dim=(2, 3))
    torch.testing.assert_close(out.axis_angle, 0.01 * pooled[:, :3])
    torch.testing.assert_close(out.translation, 0.01 * pooled[:, 3:])
    assert out.axis_angle.abs().max() < 0.05 and out.translation.abs().max() < 0.05


def test_frames_are_stacked_in_temporal_order(pose_net):
    earlier, later = torch.rand(1, 3, 32, 96), torch.rand(1, 3, 32, 96)
    with torch.no_grad():
        features = pose_net.encode(earlier, later)
        expected = pose_net.encoder(torch.cat([earlier, later], dim=1))
        swapped = pose_net(later, earlier)
        out = pose_net.decode(features)
    for a, b in zip(features, expected, strict=True):
        assert torch.equal(a, b)
    assert not torch.equal(out.translation, swapped.translation)


def test_encode_decode_equals_forward(pose_net):
    earlier, later = torch.rand(2, 3, 50, 70), torch.rand(2, 3, 50, 70)
    with torch.no_grad():
        whole = pose_net(earlier, later)
        split = pose_net.decode(pose_net.encode(earlier, later))
    assert torch.equal(whole.T_later_earlier, split.T_later_earlier)


def test_decoder_several_inputs_and_frames():
    decoder = PoseDecoder(512, num_input_features=2, num_frames_to_predict=3)
    maps = [torch.rand(2, 512, 2, 4), torch.rand(2, 512, 2, 4)]
    axis_angle, translation = decoder(maps)
    assert tuple(axis_angle.shape) == (2, 3, 3) and tuple(translation.shape) == (2, 3, 3)
    with pytest.raises(ValueError, match="expected 2 feature maps"):
        decoder(maps[0])
