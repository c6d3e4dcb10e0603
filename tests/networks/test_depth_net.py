"""DepthNet and DepthDecoder: disparity ladder for any image size, depth from disparity."""

import math

import pytest
import torch

from continual_slam.networks import DepthDecoder, DepthNet, DepthOutput


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.fixture(scope="module")
def depth_net():
    torch.manual_seed(0)
    return DepthNet().eval()


@pytest.mark.parametrize("size", [(32, 96), (37, 101), (50, 70)])
@pytest.mark.parametrize("batch", [1, 3])
def test_disparity_ladder(depth_net, size, batch):
    with torch.no_grad():
        out = depth_net(torch.rand(batch, 3, *size))
    assert isinstance(out, DepthOutput)
    assert len(out.disparities) == 4
    for s, disparity in enumerate(out.disparities):
        expected = (batch, 1, math.ceil(size[0] / 2**s), math.ceil(size[1] / 2**s))
        assert tuple(disparity.shape) == expected
        assert disparity.min() > 0 and disparity.max() < 1
    assert tuple(out.depth.shape) == (batch, 1, *size)


def test_exact_sizes_for_odd_images(depth_net):
    with torch.no_grad():
        out = depth_net(torch.rand(1, 3, 37, 101))
    sizes = [tuple(d.shape[-2:]) for d in out.disparities]
    assert sizes == [(37, 101), (19, 51), (10, 26), (5, 13)]


def test_depth_is_min_depth_over_disparity_without_max(depth_net):
    with torch.no_grad():
        out = depth_net(torch.rand(2, 3, 37, 101))
    torch.testing.assert_close(out.depth, depth_net.min_depth / out.disparities[0])


def test_depth_bounded_with_max_depth():
    net = DepthNet(min_depth=0.5, max_depth=20.0).eval()
    with torch.no_grad():
        depth = net(torch.rand(2, 3, 32, 96)).depth
    assert depth.min() >= 0.5 and depth.max() <= 20.0


def test_encode_decode_equals_forward(depth_net):
    image = torch.rand(2, 3, 50, 70)
    with torch.no_grad():
        whole = depth_net(image)
        split = depth_net.decode(depth_net.encode(image), (50, 70))
    for a, b in zip(whole.disparities, split.disparities, strict=True):
        assert torch.equal(a, b)
    assert torch.equal(whole.depth, split.depth)


@pytest.mark.parametrize("num_scales", [1, 2])
def test_fewer_scales(num_scales):
    net = DepthNet(num_scales=num_scales).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, 37, 101))
    assert len(out.disparities) == num_scales
    assert tuple(out.disparities[0].shape[-2:]) == (37, 101)


def test_decoder_output_size_follows_argument():
    decoder = DepthDecoder().eval()
    channels = (64, 64, 128, 256, 512)
    sizes = [(19, 51), (10, 26), (5, 13), (3, 7), (2, 4)]
    features = [torch.rand(1, c, *hw) for c, hw in zip(channels, sizes, strict=True)]
    with torch.no_grad():
        disparities = decoder(features, (38, 102))
    assert tuple(disparities[0].shape[-2:]) == (38, 102)
    assert [tuple(d.shape[-2:]) for d in disparities[1:]] == sizes[:3]


def test_decoder_rejects_wrong_feature_count():
    with pytest.raises(ValueError, match="5 feature maps"):
        DepthDecoder()([torch.rand(1, 512, 1, 3)], (32, 96))
