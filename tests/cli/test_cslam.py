import shutil
import subprocess
import sys
from pathlib import Path

import yaml
from tests.testing.configs import CONF_DIR, compose_config, config_options

from continual_slam.cli.main import main
from continual_slam.registry import REGISTRIES


def test_list_prints_every_registered_name(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for kind, registry in REGISTRIES.items():
        assert f"{kind}:" in out
        for name in registry.names():
            assert name in out


def test_console_script_help_lists_subcommands():
    cslam = Path(sys.executable).with_name("cslam")
    executable = str(cslam) if cslam.exists() else shutil.which("cslam")
    assert executable, "the cslam console script is not installed"
    result = subprocess.run(
        [executable, "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0
    assert "list" in result.stdout


def _listed(kind: str, capsys) -> dict[str, str]:
    """`cslam list <kind>`'s lines as {name: description}."""
    assert main(["list", kind]) == 0
    header, *lines = capsys.readouterr().out.splitlines()
    assert header == f"{kind}:"
    return dict(line.strip().split(maxsplit=1) for line in lines)


def test_list_strategies_gives_every_strategy_yaml_a_whole_sentence(capsys):
    listed = _listed("strategies", capsys)
    options = config_options("strategy")
    assert {"replay", "frozen", "ewc", "lwf"} <= set(options)
    assert set(options) | set(REGISTRIES["strategies"].names()) == set(listed)
    for name in options:
        description = listed[name]
        assert description.endswith((".", "!", "?")), f"{name}: cut mid-sentence: {description!r}"
    # the registered strategies' first docstring sentence, whole where it spans two lines
    assert listed["general"].endswith("earlier environment, and produces the odometry itself.")
    # presets and aliases: what they compose, then their YAML's header comment
    for path in sorted((CONF_DIR / "strategy").glob("*.yaml")):
        defaults = (yaml.safe_load(path.read_text()) or {}).get("defaults", [])
        bases = [d for d in defaults if isinstance(d, str) and d != "_self_"]
        if bases:
            assert listed[path.stem].startswith((f"{bases[0]} + ", f"= {bases[0]}:")), path.stem
    assert listed["ewc"].startswith(
        "expert + ewc add-on on network (ewc_lambda 100, fisher_decay 1, mode online): B_expert"
    )
    assert listed["dual_ewc"].startswith("dual + ewc add-on on generalizer (ewc_lambda 100")
    assert listed["replay"].startswith("= general: Pure replay")
    assert listed["frozen"].startswith("= fixed: Frozen")


def test_list_of_other_kinds_gives_whole_first_sentences(capsys):
    listed = _listed("addons", capsys)
    assert set(listed) == set(REGISTRIES["addons"].names())
    assert listed["ewc"].endswith("a Fisher-weighted pull to the weights of earlier scenes.")
    assert listed["distill"].endswith("towards the learner at scene start.")  # not its options


def test_replay_and_frozen_are_general_and_fixed():
    for alias, strategy in [("replay", "general"), ("frozen", "fixed")]:
        aliased = compose_config("train", [f"strategy={alias}"]).strategy
        assert aliased == compose_config("train", [f"strategy={strategy}"]).strategy, alias


def test_first_sentence_joins_lines_and_skips_abbreviations():
    from continual_slam.cli.listing import first_sentence

    text = "MIR (Aljundi et al. 2019): replay, e.g. the\n  worst ones. candidates: 3.\n\n  More."
    assert first_sentence(text) == "MIR (Aljundi et al. 2019): replay, e.g. the worst ones."
