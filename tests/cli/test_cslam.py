import shutil
import subprocess
import sys
from pathlib import Path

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
