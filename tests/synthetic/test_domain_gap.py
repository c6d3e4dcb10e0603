"""The domain gap is real: networks pre-trained a little on the pre-training environment have a
clearly higher photometric loss on every other environment than on their own (minutes)."""

import json
import subprocess
import sys

import pytest

PRETRAINING_ENVIRONMENT = "cityscapes_like"


@pytest.mark.slow
@pytest.mark.timeout(3600)  # about 2 minutes on an idle 2-core machine, far more when it is busy
def test_pretrained_networks_do_worse_on_other_environments(repo_root, tmp_path):
    result = tmp_path / "gap.json"
    command = [
        sys.executable,
        str(repo_root / "scripts" / "domain_gap_synthetic.py"),
        "--train-envs", PRETRAINING_ENVIRONMENT,
        "--steps", "150",
        "--frames", "200",
        "--height", "32",
        "--width", "96",
        "--eval-triplets", "16",
        "--cache-dir", str(tmp_path / "cache"),
        "--json", str(result),
    ]  # fmt: skip
    subprocess.run(command, check=True, timeout=3000)
    losses = json.loads(result.read_text())["losses"][PRETRAINING_ENVIRONMENT]
    own = losses.pop(PRETRAINING_ENVIRONMENT)
    for other, loss in losses.items():
        assert loss > 1.1 * own, f"{other}: {loss:.4f} is not clearly above {own:.4f}"
