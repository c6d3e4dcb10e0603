"""A run folder's fingerprint: every result-changing setting counts, key by key; a resume with
other settings is refused before any work, naming the keys; a failed start leaves no state."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf, open_dict
from tests.testing.configs import compose_config

from continual_slam.adaptation.options import AdaptationOptions
from continual_slam.deploy.adapt import run_adaptation
from continual_slam.deploy.fingerprint import NEUTRAL_KEYS, config_fingerprint, is_neutral
from continual_slam.run_fingerprint import (
    FINGERPRINT_FILE,
    FingerprintMismatch,
    RunFingerprint,
    check_fingerprint,
)

TOY = [
    "experiment=smoke",
    "dataset=toy",
    "stream=single",
    "logger=none",
    "adaptation.update_cycles=2",
    "dataset.num_frames=5",
    "dataset.height=32",
    "dataset.width=64",
    "strategy=expert",
]


def _toy_config(*overrides: str):
    cfg = compose_config("train", [*TOY, *overrides])
    with open_dict(cfg):
        cfg.trainer.enable_progress_bar = False
        cfg.outputs.figures = False
        cfg.stream.scenes = [{**cfg.dataset, "seed": s, "environment": f"env{s}"} for s in (0, 1)]
    return cfg


def _leaves(node, prefix=""):
    """(dotted key, value) of every leaf of nested dicts and lists."""
    if isinstance(node, dict) and node:
        for key, value in node.items():
            yield from _leaves(value, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(node, list) and node:
        for index, value in enumerate(node):
            yield from _leaves(value, f"{prefix}.{index}")
    else:
        yield prefix, node


def _changed(value):
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value + 1
    if isinstance(value, str):
        return value + "_other"
    return 1  # None, {} and []


def _set(container: dict, key: str, value) -> None:
    *path, last = key.split(".")
    node = container
    for part in path:
        node = node[int(part)] if isinstance(node, list) else node[part]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


@pytest.mark.parametrize("experiment", [None, "smoke", "protocol_smoke"])
def test_every_setting_changes_the_fingerprint_unless_it_is_declared_neutral(experiment):
    """Each leaf of the composed config, changed alone, changes the digest exactly when it is
    not neutral: a new option counts without being listed anywhere."""
    overrides = [f"experiment={experiment}"] if experiment else []
    cfg = compose_config("train", overrides)
    with open_dict(cfg):
        del cfg["logger"]  # its save_dir resolves inside a Hydra job alone (and it is neutral)
    container = OmegaConf.to_container(cfg, resolve=True)
    digest = config_fingerprint(container).digest
    assert digest == config_fingerprint(compose_config("train", overrides)).digest
    leaves = list(_leaves(container))
    assert len(leaves) > 100
    for key, value in leaves:
        changed = json.loads(json.dumps(container))
        _set(changed, key, _changed(value))
        moved = config_fingerprint(changed).digest != digest
        neutral = any(is_neutral(".".join(key.split(".")[:n])) for n in range(1, 99))
        assert moved != neutral, f"{key}: neutral={neutral}, but the digest moved={moved}"


def test_every_typed_adaptation_option_is_in_the_fingerprint_or_declared_neutral():
    settings = config_fingerprint(compose_config("train")).settings

    def names(options, prefix):
        for option in dataclasses.fields(options):
            key, value = f"{prefix}.{option.name}", getattr(options, option.name)
            yield from names(value, key) if dataclasses.is_dataclass(value) else [key]

    for key in names(AdaptationOptions(), "adaptation"):
        counted = key in settings or any(k.startswith(key + ".") for k in settings)
        assert counted != (key in NEUTRAL_KEYS), key


def test_a_weights_file_counts_by_its_content_not_its_path(tmp_path: Path):
    first, moved, other = tmp_path / "a.pt", tmp_path / "b.pt", tmp_path / "c.pt"
    first.write_bytes(b"weights")
    moved.write_bytes(b"weights")
    other.write_bytes(b"other weights")

    def digest(path):
        return config_fingerprint(compose_config("train", [f"model.weights.path={path}"])).digest

    assert digest(first) == digest(moved) != digest(other)
    settings = config_fingerprint(compose_config("train", [f"model.weights.path={first}"]))
    assert settings.settings["model.weights.path"].startswith("sha256:")


def test_differences_name_changed_added_and_removed_keys():
    before = RunFingerprint({"a": 1, "b": 2, "c": 3})
    after = RunFingerprint({"a": 1, "b": 5, "d": 4})
    assert before.differences(after) == {
        "b": (2, 5),
        "c": (3, "(unset)"),
        "d": ("(unset)", 4),
    }


def test_a_changed_setting_is_refused_before_any_work_and_forced_knowingly(
    tmp_path: Path, monkeypatch
):
    import continual_slam.deploy.adapt as adapt

    run_adaptation(_toy_config(), tmp_path)
    saved = json.loads((tmp_path / "state" / FINGERPRINT_FILE).read_text())
    assert saved["settings"]["adaptation.update_cycles"] == 2
    assert saved["keys"] == sorted(saved["settings"]) and len(saved["digest"]) == 64
    state_before = (tmp_path / "state" / "strategy.pt").read_bytes()

    def no_work(*args, **kwargs):
        raise AssertionError("the deployment was built before the settings were checked")

    monkeypatch.setattr(adapt, "deployment_from_config", no_work)
    with pytest.raises(FingerprintMismatch, match=r"adaptation\.update_cycles \(2 there, 5 now\)"):
        run_adaptation(_toy_config("adaptation.update_cycles=5"), tmp_path)
    monkeypatch.undo()
    assert (tmp_path / "state" / "strategy.pt").read_bytes() == state_before

    # neutral settings resume (nothing left to run: the state stays as it was)
    run_adaptation(_toy_config("outputs.video=true", "adaptation.num_workers=0"), tmp_path)
    assert (tmp_path / "state" / "strategy.pt").read_bytes() == state_before

    # forced: recorded with the next saved state
    with open_dict(cfg := _toy_config("adaptation.update_cycles=5", "resume=force")):
        cfg.stream.scenes.append({**cfg.stream.scenes[1], "seed": 2, "environment": "env2"})
    run_adaptation(cfg, tmp_path)
    forced = json.loads((tmp_path / "state" / FINGERPRINT_FILE).read_text())
    assert forced["settings"]["adaptation.update_cycles"] == 5
    (change,) = forced["forced_resumes"]
    assert change["differences"]["adaptation.update_cycles"] == [2, 5]
    assert "stream.scenes.2.seed" in change["differences"]


def test_a_run_that_fails_before_its_first_scene_leaves_no_state(tmp_path: Path):
    broken = _toy_config()
    with open_dict(broken):
        broken.stream.scenes[0]["_target_"] = "continual_slam.synthetic.NoSuchDataset"
    with pytest.raises(Exception, match="NoSuchDataset"):
        run_adaptation(broken, tmp_path)
    assert not (tmp_path / "state").exists() or not any((tmp_path / "state").iterdir())
    assert check_fingerprint(tmp_path / "state", config_fingerprint(_toy_config())) is not None
    # the corrected command starts over in the same folder (nothing to resume, nothing refused)
    summary = json.loads(run_adaptation(_toy_config("seed=3"), tmp_path).read_text())
    assert len(summary["scenes"]) == 2
    saved = json.loads((tmp_path / "state" / FINGERPRINT_FILE).read_text())
    assert saved["settings"]["seed"] == 3
