"""ResNetEncoder: feature ladder, input normalisation, local weights files."""

import math

import pytest
import torch
import torchvision

from continual_slam.networks import ResNetEncoder


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.fixture
def torchvision_weights(tmp_path):
    """A torchvision-style ResNet-18 state dict on disk, fc included."""
    path = tmp_path / "resnet18.pth"
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), path)
    return path


@pytest.mark.parametrize("size", [(32, 96), (37, 101)])
@pytest.mark.parametrize("num_input_images", [1, 2])
def test_feature_ladder(size, num_input_images):
    encoder = ResNetEncoder(num_input_images=num_input_images).eval()
    image = torch.rand(2, 3 * num_input_images, *size)
    with torch.no_grad():
        features = encoder(image)
    assert len(features) == 5
    for s, (feature, channels) in enumerate(zip(features, encoder.num_channels, strict=True), 1):
        expected = (2, channels, math.ceil(size[0] / 2**s), math.ceil(size[1] / 2**s))
        assert tuple(feature.shape) == expected
    assert encoder.num_channels == (64, 64, 128, 256, 512)


def test_normalises_input_inside():
    encoder = ResNetEncoder().eval()
    image = torch.rand(1, 3, 32, 96)
    r = encoder.resnet
    with torch.no_grad():
        expected = r.relu(r.bn1(r.conv1((image - 0.45) / 0.225)))
        torch.testing.assert_close(encoder(image)[0], expected, rtol=0, atol=0)


def test_has_no_classifier():
    encoder = ResNetEncoder()
    assert not any(k.startswith("resnet.fc.") for k in encoder.state_dict())


def test_loads_torchvision_file_ignoring_fc(torchvision_weights):
    source = torch.load(torchvision_weights, weights_only=True)
    encoder = ResNetEncoder(weights_path=torchvision_weights)
    own = encoder.resnet.state_dict()
    for key, value in source.items():
        if not key.startswith("fc."):
            assert torch.equal(own[key], value), key


def test_fc_of_any_shape_is_ignored(tmp_path):
    state = torchvision.models.resnet18(weights=None).state_dict()
    state["fc.weight"] = torch.zeros(10, 7)
    state["fc.bias"] = torch.zeros(10)
    path = tmp_path / "other_head.pth"
    torch.save(state, path)
    ResNetEncoder(weights_path=path)


def test_multi_image_conv1_from_three_channel_file(torchvision_weights):
    source = torch.load(torchvision_weights, weights_only=True)
    encoder = ResNetEncoder(num_input_images=2, weights_path=torchvision_weights)
    conv1 = encoder.resnet.conv1.weight
    assert conv1.shape == (64, 6, 7, 7)
    expected = torch.cat([source["conv1.weight"], source["conv1.weight"]], dim=1) / 2
    torch.testing.assert_close(conv1.detach(), expected, rtol=0, atol=0)
    assert torch.equal(encoder.resnet.layer4[1].bn2.running_var, source["layer4.1.bn2.running_var"])


def test_legacy_file_without_num_batches_tracked(tmp_path):
    state = torchvision.models.resnet18(weights=None).state_dict()
    state = {k: v for k, v in state.items() if not k.endswith("num_batches_tracked")}
    path = tmp_path / "legacy.pth"
    torch.save(state, path)
    encoder = ResNetEncoder(weights_path=path)
    assert torch.equal(encoder.resnet.bn1.weight.detach(), state["bn1.weight"])


def test_wrong_shape_names_file_and_key(tmp_path):
    state = torchvision.models.resnet18(weights=None).state_dict()
    state["layer2.0.conv1.weight"] = torch.zeros(128, 32, 3, 3)
    path = tmp_path / "bad_shape.pth"
    torch.save(state, path)
    with pytest.raises(ValueError, match="bad_shape.pth") as info:
        ResNetEncoder(weights_path=path)
    message = str(info.value)
    assert "layer2.0.conv1.weight" in message
    assert "(128, 32, 3, 3)" in message and "(128, 64, 3, 3)" in message


def test_missing_and_unexpected_keys_name_file(tmp_path):
    state = torchvision.models.resnet18(weights=None).state_dict()
    del state["layer3.1.bn2.bias"]
    state["resnet.conv1.weight"] = torch.zeros(64, 3, 7, 7)
    path = tmp_path / "odd_keys.pth"
    torch.save(state, path)
    with pytest.raises(ValueError, match="odd_keys.pth") as info:
        ResNetEncoder(weights_path=path)
    assert "missing keys: layer3.1.bn2.bias" in str(info.value)
    assert "unexpected keys: resnet.conv1.weight" in str(info.value)


def test_missing_weights_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.pth"):
        ResNetEncoder(weights_path=tmp_path / "nowhere.pth")
