"""Loop detection: the descriptor memory and search, LoopNet, the fallback, a real loop scene."""

from __future__ import annotations

import logging

import pytest
import torch
import torchvision
from tests.slam.support import FIRST_LAP_FRAMES, thumbnail_descriptor

from continual_slam.networks import DepthNet
from continual_slam.slam.loop_detector import (
    LoopDetector,
    LoopNet,
    build_descriptor,
    pooled_encoder_descriptor,
)


def unit(*values: float) -> torch.Tensor:
    v = torch.tensor(values, dtype=torch.float32)
    return v / v.norm()


def test_detector_proposes_the_most_similar_old_frame_above_the_threshold():
    detector = LoopDetector(similarity_threshold=0.95, exclude_recent=2, search_every=1, cooldown=0)
    places = [unit(1, 0, 0), unit(0, 1, 0), unit(0, 0, 1), unit(1, 1, 0)]
    assert [detector.add(p) for p in places] == [None] * 4
    candidate = detector.add(unit(0, 1, 0.05))  # frame 4 returns to frame 1's place
    assert (candidate.key_earlier, candidate.key_later) == (1, 4)
    assert candidate.similarity == pytest.approx(float(unit(0, 1, 0.05) @ unit(0, 1, 0)))
    assert detector.add(unit(1, 0, 1)) is None  # similar to nothing enough
    assert len(detector) == 6


def test_detector_never_matches_the_most_recent_frames():
    detector = LoopDetector(similarity_threshold=0.9, exclude_recent=3, search_every=1, cooldown=0)
    same = unit(1, 2, 3)
    proposals = [detector.add(same) for _ in range(6)]
    assert proposals[:4] == [None] * 4  # frames 1..3 have only excluded (recent) frames before
    assert [(c.key_earlier, c.key_later) for c in proposals[4:]] == [(0, 4), (0, 5)]


def test_search_every_and_cooldown_limit_the_searches():
    detector = LoopDetector(similarity_threshold=0.9, exclude_recent=1, search_every=2, cooldown=4)
    same = unit(1, 1, 1)
    found = {}
    for key in range(12):
        candidate = detector.add(same)
        if candidate is not None:
            found[key] = candidate
            if key == 2:
                detector.accepted(candidate)
    # searched only on even keys; after the loop accepted at 2, keys 3..5 are cooling down
    assert sorted(found) == [2, 6, 8, 10]


def test_non_finite_descriptor_is_stored_but_never_matches():
    detector = LoopDetector(similarity_threshold=0.5, exclude_recent=0, search_every=1, cooldown=0)
    detector.add(unit(1, 0, 0))
    assert detector.add(torch.tensor([float("nan"), 0.0, 0.0])) is None
    candidate = detector.add(unit(1, 0, 0.1))
    assert candidate.key_earlier == 0  # the NaN frame (key 1) is not a match
    assert detector.add(unit(0, 0, 1)) is None


def test_memory_grows_past_its_first_allocation():
    generator = torch.Generator().manual_seed(0)
    places = torch.nn.functional.normalize(torch.randn(300, 64, generator=generator), dim=1)
    detector = LoopDetector(
        similarity_threshold=0.99, exclude_recent=10, search_every=1, cooldown=0
    )
    assert all(detector.add(p) is None for p in places)  # random places never match
    candidate = detector.add(places[150])
    assert len(detector) == 301 and candidate.key_earlier == 150
    detector.reset()
    assert len(detector) == 0 and detector.add(places[0]) is None


def test_loopnet_gives_frozen_unit_norm_576_d_descriptors():
    torch.manual_seed(0)
    net = LoopNet()
    net.train()  # stays in eval: batch norm keeps its statistics
    assert not net.training and not any(p.requires_grad for p in net.parameters())
    images = torch.rand(2, 3, 48, 160)
    descriptors = net(images)
    assert descriptors.shape == (2, LoopNet.feature_dim)
    torch.testing.assert_close(descriptors.norm(dim=1), torch.ones(2))
    torch.testing.assert_close(net(images[:1]), descriptors[:1])


def test_loopnet_loads_a_torchvision_state_dict_strictly(tmp_path):
    torch.manual_seed(1)
    source = torchvision.models.mobilenet_v3_small(weights=None)
    path = tmp_path / "mobilenet_v3_small.pth"
    torch.save(source.state_dict(), path)
    net = LoopNet(path)
    source.eval()
    images = torch.rand(1, 3, 64, 64)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    with torch.no_grad():
        expected = source.avgpool(source.features((images - mean) / std)).flatten(1)
    torch.testing.assert_close(net(images), torch.nn.functional.normalize(expected, dim=1))

    broken = source.state_dict()
    broken.pop("features.0.0.weight")
    torch.save(broken, tmp_path / "broken.pth")
    with pytest.raises(ValueError, match="missing keys: features.0.0.weight"):
        LoopNet(tmp_path / "broken.pth")
    with pytest.raises(FileNotFoundError):
        LoopNet(tmp_path / "absent.pth")


def test_without_weights_the_depth_encoder_stands_in_with_a_warning(caplog):
    torch.manual_seed(0)
    depth_net = DepthNet().eval()
    with caplog.at_level(logging.WARNING, logger="continual_slam.slam.loop_detector"):
        describe = build_descriptor(None, depth_net)
    assert "no LoopNet weights" in caplog.text
    images = torch.rand(2, 3, 32, 96)
    descriptors = describe(images)
    assert descriptors.shape == (2, 512)
    torch.testing.assert_close(descriptors, pooled_encoder_descriptor(depth_net)(images))
    torch.testing.assert_close(descriptors.norm(dim=1), torch.ones(2))
    loopnet = LoopNet()
    assert build_descriptor(loopnet, depth_net) is loopnet


def test_detector_finds_the_true_revisits_of_a_loop_scene_and_no_false_loop(loop_scene):
    """Rendered two-lap scene, 'tiny image' descriptor (no ImageNet weights can be loaded here):
    proves that memory, exclusion and threshold find revisits the ground truth confirms (same
    place within 6 m, same heading within 20 degrees) and nothing else: the first lap proposes
    nothing until it approaches its start. It says nothing about how well MobileNet features
    recognise places."""
    detector = LoopDetector(similarity_threshold=0.9, exclude_recent=20, search_every=1, cooldown=0)
    candidates = []
    for frame in loop_scene.frames:
        candidate = detector.add(thumbnail_descriptor(frame.image[None])[0])
        if candidate is not None:
            candidates.append(candidate)
    revisit = loop_scene.first_revisit_frame
    assert revisit == FIRST_LAP_FRAMES
    assert len(candidates) >= 15
    assert min(c.key_later for c in candidates) in range(revisit - 3, revisit + 3)
    false = [c for c in candidates if not loop_scene.near(c.key_earlier, c.key_later, 6.0)]
    assert false == []
    assert sum(loop_scene.near(c.key_earlier, c.key_later, 1.5) for c in candidates) >= 10


def test_random_loopnet_matches_exact_repeats_only(loop_scene):
    """Random-init LoopNet (the only MobileNet available offline) at the paper's threshold 0.99:
    over the first lap it proposes nothing; views shown again (pixel-identical repeats of frames
    20..29) are matched to the very frames they repeat. Random features separate exact repeats,
    not the re-observed places of a second lap."""
    torch.manual_seed(0)
    loopnet = LoopNet()
    detector = LoopDetector(
        similarity_threshold=0.99, exclude_recent=20, search_every=1, cooldown=0
    )
    first_lap = [f.image for f in loop_scene.frames[:FIRST_LAP_FRAMES]]
    repeats = list(range(20, 30))
    images = torch.stack(first_lap + [first_lap[k] for k in repeats])
    descriptors = torch.cat([loopnet(chunk) for chunk in images.split(32)])
    proposals = [detector.add(d) for d in descriptors]
    assert proposals[:FIRST_LAP_FRAMES] == [None] * FIRST_LAP_FRAMES
    matched = [c.key_earlier if c is not None else None for c in proposals[FIRST_LAP_FRAMES:]]
    assert matched == repeats
