"""Checkpoint import/export: CL-SLAM and Monodepth2 folders, and this project's own file format.

The foreign layouts are built independently of the code under test: a minimal Monodepth2
reimplementation below produces the Monodepth2 key names from its own OrderedDict/ModuleList
ordering (and is the reference forward pass), and the CL-SLAM names are written out by hand.
"""

import re
from collections import OrderedDict

import pytest
import torch
import torch.nn.functional as F
import torchvision
from tests.testing.weights import randomise
from torch import nn

from continual_slam.networks import (
    DepthNet,
    PoseNet,
    load_clslam_weights,
    load_monodepth2_weights,
    load_weights,
    save_weights,
    to_clslam_state_dicts,
    to_monodepth2_state_dicts,
)

ENC = (64, 64, 128, 256, 512)
DEC = (16, 32, 64, 128, 256)


class M2Conv3x3(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(cin, cout, 3)

    def forward(self, x):
        return self.conv(self.pad(x))


class M2ConvBlock(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = M2Conv3x3(cin, cout)
        self.nonlin = nn.ELU()

    def forward(self, x):
        return self.nonlin(self.conv(x))


class M2Encoder(nn.Module):
    def __init__(self, num_input_images=1):
        super().__init__()
        self.encoder = torchvision.models.resnet18(weights=None)
        if num_input_images > 1:
            self.encoder.conv1 = nn.Conv2d(3 * num_input_images, 64, 7, 2, 3, bias=False)

    def forward(self, x):
        e = self.encoder
        f = [e.relu(e.bn1(e.conv1((x - 0.45) / 0.225)))]
        f.append(e.layer1(e.maxpool(f[-1])))
        for layer in (e.layer2, e.layer3, e.layer4):
            f.append(layer(f[-1]))
        return f


class M2DepthDecoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.convs = OrderedDict()
        for i in range(4, -1, -1):
            self.convs[("upconv", i, 0)] = M2ConvBlock(ENC[-1] if i == 4 else DEC[i + 1], DEC[i])
            self.convs[("upconv", i, 1)] = M2ConvBlock(DEC[i] + (ENC[i - 1] if i else 0), DEC[i])
        for s in range(4):
            self.convs[("dispconv", s)] = M2Conv3x3(DEC[s], 1)
        self.decoder = nn.ModuleList(list(self.convs.values()))

    def forward(self, features):
        out = {}
        x = features[-1]
        for i in range(4, -1, -1):
            x = [F.interpolate(self.convs[("upconv", i, 0)](x), scale_factor=2, mode="nearest")]
            if i > 0:
                x.append(features[i - 1])
            x = self.convs[("upconv", i, 1)](torch.cat(x, 1))
            if i < 4:
                out[i] = torch.sigmoid(self.convs[("dispconv", i)](x))
        return [out[s] for s in range(4)]


class M2PoseDecoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.convs = OrderedDict()
        self.convs["squeeze"] = nn.Conv2d(512, 256, 1)
        self.convs[("pose", 0)] = nn.Conv2d(256, 256, 3, 1, 1)
        self.convs[("pose", 1)] = nn.Conv2d(256, 256, 3, 1, 1)
        self.convs[("pose", 2)] = nn.Conv2d(256, 6, 1)
        self.net = nn.ModuleList(list(self.convs.values()))

    def forward(self, features):
        out = torch.relu(self.convs["squeeze"](features[-1]))
        for i in range(3):
            out = self.convs[("pose", i)](out)
            if i != 2:
                out = torch.relu(out)
        out = 0.01 * out.mean(3).mean(2).view(-1, 6)
        return out[:, :3], out[:, 3:]


@pytest.fixture(scope="module")
def reference():
    torch.manual_seed(1)
    return {
        "encoder": randomise(M2Encoder()),
        "depth": randomise(M2DepthDecoder()),
        "pose_encoder": randomise(M2Encoder(num_input_images=2)),
        "pose": randomise(M2PoseDecoder()),
    }


@pytest.fixture
def fresh_nets():
    torch.manual_seed(2)
    return DepthNet().eval(), PoseNet().eval()


@pytest.fixture(scope="module")
def source_nets():
    torch.manual_seed(3)
    return randomise(DepthNet()), randomise(PoseNet())


def _clslam_layout(reference):
    """The authors' release layout, keys written out from the naming rules (built by the
    authors' own code in tests/networks/test_clslam_release.py)."""

    def encoder(ref):
        state = {f"resnet.{k}": v for k, v in ref.encoder.state_dict().items()}
        assert "resnet.fc.weight" in state and "resnet.fc.bias" in state
        state["height"] = torch.zeros(192)
        state["width"] = torch.zeros(640)
        return state

    decoder = {}
    for i in range(5):
        for j in range(2):
            conv = reference["depth"].convs[("upconv", i, j)].conv.conv
            decoder[f"upconv_{i}_{j}.conv.conv.weight"] = conv.weight.detach()
            decoder[f"upconv_{i}_{j}.conv.conv.bias"] = conv.bias.detach()
    for s in range(4):
        conv = reference["depth"].convs[("dispconv", s)].conv
        decoder[f"dispconv_{s}.conv.weight"] = conv.weight.detach()
        decoder[f"dispconv_{s}.conv.bias"] = conv.bias.detach()
    pose = {}
    for name, key in [
        ("squeeze", "squeeze"),
        ("pose_0", ("pose", 0)),
        ("pose_1", ("pose", 1)),
        ("pose_2", ("pose", 2)),
    ]:
        pose[f"{name}.weight"] = reference["pose"].convs[key].weight.detach()
        pose[f"{name}.bias"] = reference["pose"].convs[key].bias.detach()
    # The release predicts two frames (num_frames_to_predict_for=2): channels 6-11 of pose_2
    # exist but are never read; random values here, so reading them would show.
    second_frame = torch.Generator().manual_seed(7)
    for param in ("weight", "bias"):
        first = pose[f"pose_2.{param}"]
        second = torch.randn(first.shape, generator=second_frame) * 0.05
        pose[f"pose_2.{param}"] = torch.cat([first, second])
    return {
        "depth_encoder.pth": encoder(reference["encoder"]),
        "depth_decoder.pth": decoder,
        "pose_encoder.pth": encoder(reference["pose_encoder"]),
        "pose_decoder.pth": pose,
    }


def _monodepth2_layout(reference):
    """Monodepth2's layout: the reference modules' own state dicts plus encoder.pth's extras."""
    files = {name + ".pth": module.state_dict() for name, module in reference.items()}
    files["encoder.pth"].update(height=192, width=640, use_stereo=False)
    return files


def _write(folder, files):
    folder.mkdir(exist_ok=True)
    for name, state in files.items():
        torch.save(state, folder / name)
    return folder


def _reference_outputs(reference, earlier, later):
    disparities = reference["depth"](reference["encoder"](later))
    pose_features = reference["pose_encoder"](torch.cat([earlier, later], 1))
    return disparities, reference["pose"](pose_features)


def _assert_same_outputs(
    depth_net, pose_net, expected_disparities, expected_pose, images, exact=True
):
    """Bit-exact against our own nets; against the reference, only float summation order
    differs (its pose decoder averages W then H), far below what a misplaced tensor causes."""
    tolerance = {"rtol": 0, "atol": 0} if exact else {"rtol": 1e-6, "atol": 1e-9}
    earlier, later = images
    depth = depth_net(later)
    pose = pose_net(earlier, later)
    for ours, theirs in zip(depth.disparities, expected_disparities, strict=True):
        torch.testing.assert_close(ours, theirs, **tolerance)
    torch.testing.assert_close(pose.axis_angle, expected_pose[0], **tolerance)
    torch.testing.assert_close(pose.translation, expected_pose[1], **tolerance)


@pytest.fixture
def images():
    torch.manual_seed(4)
    # A multiple of 32 whose /32 map is 2 pixels high, so Monodepth2's fixed x2 upsampling
    # and reflection padding apply unchanged in the reference.
    return torch.rand(2, 3, 64, 192), torch.rand(2, 3, 64, 192)


@torch.no_grad()
@pytest.mark.parametrize("layout", ["clslam", "monodepth2"])
def test_foreign_layout_matches_reference(tmp_path, reference, fresh_nets, images, layout):
    depth_net, pose_net = fresh_nets
    if layout == "clslam":
        folder = _write(tmp_path / "clslam", _clslam_layout(reference))
        torch.save({"state": {}, "param_groups": []}, folder / "optimizer.pth")
        load_clslam_weights(folder, depth_net, pose_net)
    else:
        folder = _write(tmp_path / "monodepth2", _monodepth2_layout(reference))
        load_monodepth2_weights(folder, depth_net, pose_net)
    expected = _reference_outputs(reference, *images)
    _assert_same_outputs(depth_net, pose_net, *expected, images, exact=False)


@torch.no_grad()
def test_monodepth2_depth_only(tmp_path, reference, fresh_nets, images):
    depth_net, _ = fresh_nets
    files = _monodepth2_layout(reference)
    folder = _write(tmp_path / "m2", {k: files[k] for k in ("encoder.pth", "depth.pth")})
    load_monodepth2_weights(folder, depth_net)
    expected = reference["depth"](reference["encoder"](images[1]))
    for ours, theirs in zip(depth_net(images[1]).disparities, expected, strict=True):
        torch.testing.assert_close(ours, theirs, rtol=0, atol=0)


def test_monodepth2_export_has_reference_keys(reference, source_nets):
    depth_net, pose_net = source_nets
    files = to_monodepth2_state_dicts(depth_net, pose_net, image_size=(192, 640))
    for name, module in reference.items():
        expected = {k for k in module.state_dict() if not k.startswith("encoder.fc.")}
        if name == "encoder":
            expected |= {"height", "width", "use_stereo"}
        assert set(files[name + ".pth"]) == expected, name
    assert files["encoder.pth"]["height"] == 192 and files["encoder.pth"]["width"] == 640


def test_clslam_export_has_release_keys(reference, source_nets):
    files = to_clslam_state_dicts(*source_nets)
    release = _clslam_layout(reference)
    junk = {"height", "width", "resnet.fc.weight", "resnet.fc.bias"}
    for name, state in release.items():
        expected = {k for k in state if k not in junk}
        if "encoder" in name:
            expected |= {k for k in files[name] if k.endswith("num_batches_tracked")}
        assert set(files[name]) == expected, name


@torch.no_grad()
@pytest.mark.parametrize("layout", ["clslam", "monodepth2"])
def test_export_import_round_trip(tmp_path, source_nets, fresh_nets, layout):
    torch.manual_seed(5)
    images = torch.rand(2, 3, 37, 101), torch.rand(2, 3, 37, 101)
    src_depth, src_pose = source_nets
    expected_disparities = src_depth(images[1]).disparities
    src = src_pose(*images)
    if layout == "clslam":
        files = to_clslam_state_dicts(src_depth, src_pose)
        for name in ("depth_encoder.pth", "pose_encoder.pth"):
            files[name] = {
                **files[name],
                "height": torch.zeros(192),
                "width": torch.zeros(640),
                "resnet.fc.weight": torch.zeros(1000, 512),
                "resnet.fc.bias": torch.zeros(1000),
            }
        load = load_clslam_weights
    else:
        files = to_monodepth2_state_dicts(src_depth, src_pose, image_size=(37, 101))
        load = load_monodepth2_weights
    folder = _write(tmp_path / layout, files)
    depth_net, pose_net = fresh_nets
    load(folder, depth_net, pose_net)
    _assert_same_outputs(
        depth_net, pose_net, expected_disparities, (src.axis_angle, src.translation), images
    )


def test_wrong_shape_is_refused_and_nothing_loaded(tmp_path, reference, fresh_nets):
    depth_net, pose_net = fresh_nets
    files = _clslam_layout(reference)
    files["depth_decoder.pth"]["upconv_4_0.conv.conv.weight"] = torch.zeros(256, 511, 3, 3)
    folder = _write(tmp_path / "clslam", files)
    before = depth_net.encoder.resnet.conv1.weight.clone()
    with pytest.raises(ValueError) as info:
        load_clslam_weights(folder, depth_net, pose_net)
    message = str(info.value)
    assert "depth_decoder.pth" in message
    assert (
        "shape mismatch for upconv_4_0.conv.conv.weight: "
        "checkpoint (256, 511, 3, 3) vs model (256, 512, 3, 3)"
    ) in message
    assert torch.equal(depth_net.encoder.resnet.conv1.weight, before)


def test_missing_key_is_refused(tmp_path, reference, fresh_nets):
    files = _monodepth2_layout(reference)
    del files["pose.pth"]["net.3.bias"]
    folder = _write(tmp_path / "m2", files)
    with pytest.raises(ValueError, match=r"pose\.pth: missing keys: net\.3\.bias"):
        load_monodepth2_weights(folder, *fresh_nets)


def test_unexpected_key_is_refused(tmp_path, reference, fresh_nets):
    files = _clslam_layout(reference)
    files["pose_encoder.pth"]["resnet.layer5.weight"] = torch.zeros(1)
    folder = _write(tmp_path / "clslam", files)
    with pytest.raises(ValueError, match=r"pose_encoder\.pth: unexpected keys: resnet\.layer5"):
        load_clslam_weights(folder, *fresh_nets)


def test_non_tensor_value_is_refused(tmp_path, reference, fresh_nets):
    files = _monodepth2_layout(reference)
    files["depth.pth"]["decoder.13.conv.bias"] = 0.5
    folder = _write(tmp_path / "m2", files)
    with pytest.raises(ValueError, match=r"depth\.pth: decoder\.13\.conv\.bias is a float"):
        load_monodepth2_weights(folder, fresh_nets[0])


def test_missing_file_is_named(tmp_path, reference, fresh_nets):
    files = _clslam_layout(reference)
    del files["pose_decoder.pth"]
    folder = _write(tmp_path / "clslam", files)
    with pytest.raises(FileNotFoundError, match="pose_decoder.pth"):
        load_clslam_weights(folder, *fresh_nets)


@torch.no_grad()
def test_own_format_round_trip(tmp_path, source_nets, fresh_nets):
    path = tmp_path / "state" / "weights.pt"
    metadata = {"scene": "kitti_00", "step": 7, "lr": 1e-4, "flags": [True, None]}
    save_weights(path, *source_nets, metadata=metadata)
    save_weights(path, *source_nets, metadata=metadata)  # overwriting is atomic too
    assert [p.name for p in path.parent.iterdir()] == ["weights.pt"]
    depth_net, pose_net = fresh_nets
    assert load_weights(path, depth_net, pose_net) == metadata
    torch.manual_seed(6)
    images = torch.rand(1, 3, 37, 101), torch.rand(1, 3, 37, 101)
    src = source_nets[1](*images)
    _assert_same_outputs(
        depth_net,
        pose_net,
        source_nets[0](images[1]).disparities,
        (src.axis_angle, src.translation),
        images,
    )


def test_own_format_truncated_file(tmp_path, source_nets, fresh_nets):
    path = tmp_path / "weights.pt"
    save_weights(path, *source_nets)
    truncated = tmp_path / "truncated.pt"
    data = path.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=re.escape(str(truncated))):
        load_weights(truncated, *fresh_nets)


@pytest.mark.parametrize(
    "payload",
    [
        {"conv.weight": torch.zeros(1)},
        {"format": "continual_slam.weights", "version": 2},
        [1, 2, 3],
    ],
)
def test_own_format_refuses_foreign_torch_file(tmp_path, fresh_nets, payload):
    path = tmp_path / "foreign.pt"
    torch.save(payload, path)
    with pytest.raises(ValueError, match=re.escape(str(path))):
        load_weights(path, *fresh_nets)


def test_own_format_refuses_other_architecture(tmp_path, source_nets):
    path = tmp_path / "weights.pt"
    save_weights(path, *source_nets)
    torch.manual_seed(7)
    depth_net, pose_net = DepthNet(num_scales=2), PoseNet()
    before = pose_net.decoder.pose_2.weight.clone()
    with pytest.raises(ValueError, match=r"\[depth_net\]: unexpected keys: decoder\.convs\.disp"):
        load_weights(path, depth_net, pose_net)
    assert torch.equal(pose_net.decoder.pose_2.weight, before)


def test_own_format_missing_file(tmp_path, fresh_nets):
    with pytest.raises(FileNotFoundError, match="absent.pt"):
        load_weights(tmp_path / "absent.pt", *fresh_nets)
