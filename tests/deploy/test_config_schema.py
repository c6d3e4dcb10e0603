"""The typed `adaptation:` node: one default per option, every option settable from train.py."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from tests.testing.configs import CONF_DIR, compose_config

from continual_slam.adaptation.options import (
    AdaptationOptions,
    AdaptiveCyclesOptions,
    AsynchronousOptions,
)
from continual_slam.deploy.config_schema import (
    adaptation_options,
    pretraining_options,
    protocol_options,
)
from continual_slam.errors import ConfigError
from continual_slam.networks import PoseNet

# A valid value other than the default for every option (nested ones with a dotted name).
CHANGED = {
    "update_cycles": 3,
    "min_distance_m": 0.5,
    "freeze_encoders": False,
    "fast_path": False,
    "split_replay": True,
    "channels_last": True,
    "loss_scales": [0, 1],
    "automask": None,
    "num_workers": 1,
    "checkpoint_every_frames": 4,
    "max_speed_mps": 30.0,
    "max_consecutive_faults": 2,
    "mmap_threshold_bytes": 1048576,
    "release_heap_after_scene": False,
    "autocast": "bfloat16",
    "adaptive_cycles.enabled": True,
    "adaptive_cycles.min_relative_decrease": 0.05,
    "adaptive_cycles.min_cycles": 2,
    "adaptive_cycles.learners": ["expert"],
    "asynchronous.enabled": True,
    "asynchronous.max_lag_frames": 2,
    "asynchronous.realtime": False,
    "optimizer.lr": 0.001,
}


def _leaf_names(cls, prefix: str = "") -> list[str]:
    names = []
    for f in dataclasses.fields(cls):
        if f.name == "optimizer":
            names.append(f"{prefix}optimizer.lr")  # a _partial_ spec: its keys are free
        elif dataclasses.is_dataclass(f.default_factory if callable(f.default_factory) else None):
            names += _leaf_names(f.default_factory, f"{prefix}{f.name}.")
        else:
            names.append(prefix + f.name)
    return names


def test_the_table_covers_every_option():
    assert sorted(_leaf_names(AdaptationOptions)) == sorted(CHANGED)


def test_the_composed_defaults_are_the_dataclass_defaults():
    composed = compose_config("train").adaptation
    assert OmegaConf.to_container(composed) == dataclasses.asdict(AdaptationOptions())
    assert adaptation_options(compose_config("train")) == AdaptationOptions()


def _override(name: str, value) -> str:
    text = "null" if value is None else str(value).replace(" ", "")
    return f"adaptation.{name}={text.lower() if isinstance(value, bool) else text}"


@pytest.mark.parametrize("name", sorted(CHANGED))
def test_every_option_is_settable_from_train_py(name):
    value = CHANGED[name]
    options = adaptation_options(compose_config("train", [_override(name, value)]))
    node = options
    for part in name.split("."):
        node = node[part] if isinstance(node, dict) else getattr(node, part)
    assert node == value


def test_options_are_checked_when_built_in_python_too():
    with pytest.raises(ValueError, match="adaptation.min_distance_m must be non-negative"):
        AdaptationOptions(min_distance_m=-1.0)
    with pytest.raises(ValueError, match="need adaptation.fast_path=true"):
        AdaptationOptions(fast_path=False, split_replay=True)
    with pytest.raises(ValueError, match="max_lag_frames must be at least 1"):
        AsynchronousOptions(max_lag_frames=0)


def test_the_schema_is_found_by_a_fresh_process_through_the_hydra_plugin(tmp_path: Path):
    """Nothing of continual_slam imported first: Hydra's plugin scan registers the schema."""
    script = (
        "from hydra import compose, initialize_config_dir\n"
        f"with initialize_config_dir(config_dir={str(CONF_DIR)!r}, version_base='1.3'):\n"
        "    cfg = compose('train', ['adaptation.update_cycles=3'])\n"
        "print(cfg.adaptation.update_cycles, cfg.adaptation.asynchronous.max_lag_frames)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["3", str(AsynchronousOptions().max_lag_frames)]


def test_the_default_optimiser_steps_equal_the_per_tensor_loop():
    """`foreach` (None by default: torch's per-tensor loop on CPU, the foreach kernels on CUDA)
    changes how the kernels run, not the arithmetic."""
    spec = AdaptationOptions().optimizer
    assert spec["foreach"] is None
    results = []
    for foreach in (None, True, False):
        torch.manual_seed(0)
        net = PoseNet()
        optimizer = instantiate({**spec, "foreach": foreach})(net.decoder.parameters())
        images = torch.rand(2, 6, 32, 64, generator=torch.Generator().manual_seed(1))
        for _ in range(3):
            optimizer.zero_grad()
            pose = net(images[:, :3], images[:, 3:])
            (pose.axis_angle.square().sum() + pose.translation.abs().sum()).backward()
            optimizer.step()
        results.append([p.detach().clone() for p in net.decoder.parameters()])
    for other in results[1:]:
        assert all(torch.equal(a, b) for a, b in zip(results[0], other, strict=True))


def test_the_fast_preset_is_the_exact_options_with_its_approximations_on():
    fast = adaptation_options(compose_config("train", ["adaptation=fast"]))
    assert fast == dataclasses.replace(
        AdaptationOptions(),
        loss_scales=[0],
        split_replay=True,
        channels_last=True,
        adaptive_cycles=AdaptiveCyclesOptions(enabled=True, min_relative_decrease=0.005),
    )
    # one of its options set on the command line as well
    cycles = adaptation_options(
        compose_config("train", ["adaptation=fast", "adaptation.update_cycles=3"])
    )
    assert cycles.update_cycles == 3 and cycles.loss_scales == [0]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("protocol.strategies=[dual,dual]", "protocol.strategies must name distinct"),
        ("protocol.segment_lengths_m=[0,5]", "protocol.segment_lengths_m must be positive"),
        ("protocol.ablation.adaptive_thresholds=[0.1,0.1]", "adaptive_thresholds must be distinct"),
        ("protocol.ablation.streams=[]", "need protocol.ablation.streams"),
        ("protocol.replicates=0", "protocol.replicates must be at least 1"),
        ("protocol.fanout.replicate=0", "protocol.fanout.replicate and protocol.fanout.strategy"),
        ("protocol.fanout.merge=true", "needs protocol.fanout.folder"),
    ],
)
def test_the_protocol_options_refuse_impossible_values_naming_the_key(override, message):
    cfg = compose_config("train", ["experiment=protocol_smoke", override])
    with pytest.raises(ConfigError, match=message):
        protocol_options(cfg)


def test_the_typed_protocol_and_pretraining_nodes_fail_at_composition_on_a_wrong_key_or_type():
    for override in ("protocol.replicatez=2", "protocol.replicates=two", "pretraining.stepz=3"):
        with pytest.raises(Exception, match="protocol.replicate|pretraining.step"):
            compose_config("train", ["experiment=protocol_smoke", override])
    cfg = compose_config("train", ["experiment=protocol_smoke"])
    assert pretraining_options(cfg).steps == 4
    protocol = OmegaConf.to_container(cfg.protocol, resolve=True)
    del protocol["strategies"]  # a protocol must say what it deploys: no default
    with pytest.raises(ConfigError, match="strategies"):
        protocol_options(OmegaConf.create({"protocol": protocol}))
