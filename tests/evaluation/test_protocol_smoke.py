"""`python train.py experiment=protocol_smoke`: the whole protocol end to end, as a user runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests.testing.configs import compose_config

from continual_slam.evaluation.continual_metrics import continual_scores

STRATEGIES = ["dual", "expert", "general", "fixed"]


def check_protocol_run(run_dir: Path) -> dict:
    """The outputs of a finished protocol_smoke run (two replicates); returns its protocol.json."""
    tables = (
        "errors",
        "aq",
        "rq",
        "differences",
        "update_cycles",
        "depth_forgetting",
        "depth_matrix",
    )
    for name in tables:
        assert (run_dir / "tables" / f"{name}.md").is_file()
        assert (run_dir / "tables" / f"{name}.csv").is_file()
    for name in ("retention_trajectory", "retention_error"):
        assert (run_dir / "figures" / f"{name}.png").is_file()
    protocol = json.loads((run_dir / "protocol.json").read_text())
    assert protocol["strategies"] == STRATEGIES
    replicates = protocol["replicates"]
    assert [r["seed"] for r in replicates] == [0, 1]
    assert protocol["replicates_vary"] == "scenes and seed"
    # 6 runs per strategy and replicate; the ablation (replicate 0) reruns dual only at c other
    # than the protocol's c
    ablation_runs = [c for c in (1, 2) if c != protocol["update_cycles"]]
    assert len(protocol["runs"]) == 2 * 4 * 6 + len(ablation_runs)
    aq_streams = [tuple(s) for s in protocol["aq_streams"]]
    rq_pairs = [(tuple(s), tuple(r)) for s, r in protocol["rq_pairs"]]
    for replicate in replicates:
        assert replicate["scenes"]["k1"]["heading_change_deg"] is not None
        for strategy in STRATEGIES:
            stored = {tuple(k.split(" -> ")): v for k, v in replicate["errors"][strategy].items()}
            assert len(stored) == 8
            errors = {k: (v["t_err_percent"], v["r_err_deg_per_100m"]) for k, v in stored.items()}
            assert replicate["scores"][strategy] == continual_scores(errors, aq_streams, rq_pairs)
    assert protocol["summary"]["scores"]["dual"]["aq_trans"]["n"] == 2
    # stream=paper's held-out scenes: the accuracy matrix of c -> k1 -> r1 -> k2 -> r2
    forgetting = protocol["depth_forgetting"]
    assert forgetting["rows"] == ["start", "k1", "r1", "k2", "r2"]
    assert list(forgetting["strategies"]) == STRATEGIES
    dual = forgetting["strategies"]["dual"]["learners"]["generalizer"]["abs_rel"]
    assert [len(m) for m in dual["matrices"]] == [5, 5] and dual["bwt"]["n"] == 2
    assert protocol["git"]["commit"] and protocol["config"]["protocol"]["replicates"] == 2
    assert "| RQ | c -> k1 -> r1 | k2 |" in (run_dir / "tables" / "errors.md").read_text()
    assert list(run_dir.rglob("offline-run-*")), "results logged to an offline W&B run"
    # protocol.prune_states: no state is left once no run continues from it; progress stays
    assert not list(run_dir.glob("replicate_*/runs/*/*/state/strategy.pt"))
    assert len(list(run_dir.glob("replicate_*/runs/*/*/state/progress.json"))) == len(
        protocol["runs"]
    )
    return protocol


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_protocol_smoke_writes_the_tables_figures_and_numbers_of_the_paper(repo_root, tmp_path):
    cfg = compose_config("train", ["experiment=protocol_smoke"])
    # sized for minutes only if the experiment's values win over train.yaml's own
    assert (cfg.pretraining.steps, cfg.adaptation.update_cycles) == (4, 1), (
        "experiment=protocol_smoke does not set pretraining.steps / adaptation.update_cycles: "
        "train.yaml lists _self_ after experiment"
    )
    run_dir = tmp_path / "run"
    command = [
        sys.executable,
        "train.py",
        "experiment=protocol_smoke",
        f"stream.cache_dir={tmp_path / 'scenes'}",
        f"pretraining.cache_dir={tmp_path / 'pretrained'}",
        f"hydra.run.dir={run_dir}",
    ]
    env = {**os.environ, "HYDRA_FULL_ERROR": "1", "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    result = subprocess.run(
        command, cwd=repo_root, capture_output=True, text=True, timeout=1440, env=env
    )
    assert result.returncode == 0, result.stderr[-4000:]
    check_protocol_run(run_dir)
