"""The domain gap is real (issue 3), with the script's default settings (minutes):

- networks pre-trained a little on the pre-training environment have a clearly higher
  photometric loss on every other environment than on their own (a row of the script's table);
- on a deployment environment, networks trained there beat the pre-training environment's
  networks (a column), so image content alone cannot explain the gap and adaptation has
  something to gain.
"""

import json
import subprocess
import sys

import pytest

PRETRAINING_ENVIRONMENT = "cityscapes_like"
DEPLOYMENT_ENVIRONMENT = "robotcar_like"


@pytest.mark.slow
@pytest.mark.timeout(5400)  # about 5 minutes on an idle 2-core machine, far more when it is busy
def test_pretrained_networks_do_worse_on_other_environments(repo_root, tmp_path):
    result = tmp_path / "gap.json"
    command = [
        sys.executable,
        str(repo_root / "scripts" / "domain_gap_synthetic.py"),
        "--train-envs", PRETRAINING_ENVIRONMENT, DEPLOYMENT_ENVIRONMENT,
        "--cache-dir", str(tmp_path / "cache"),
        "--json", str(result),
    ]  # fmt: skip
    subprocess.run(command, check=True, timeout=5000)
    losses = json.loads(result.read_text())["losses"]
    pretrained = dict(losses[PRETRAINING_ENVIRONMENT])
    own = pretrained.pop(PRETRAINING_ENVIRONMENT)
    for other, loss in pretrained.items():
        assert loss > 1.1 * own, f"{other}: {loss:.4f} is not clearly above {own:.4f}"
    adapted = losses[DEPLOYMENT_ENVIRONMENT][DEPLOYMENT_ENVIRONMENT]
    transferred = losses[PRETRAINING_ENVIRONMENT][DEPLOYMENT_ENVIRONMENT]
    assert transferred > 1.1 * adapted, (
        f"on {DEPLOYMENT_ENVIRONMENT}: {PRETRAINING_ENVIRONMENT}'s networks {transferred:.4f} vs "
        f"its own {adapted:.4f}"
    )
