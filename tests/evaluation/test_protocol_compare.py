"""Two protocol runs compared on one strategy each, replicate by replicate."""

import dataclasses
from pathlib import Path

import pytest

from continual_slam.evaluation.protocol.compare import protocol_comparison_table
from continual_slam.evaluation.protocol.result import ProtocolResult

COMMITTED = Path(__file__).resolve().parents[2] / "docs/results/protocol_32x96/protocol.json"


@pytest.fixture(scope="module")
def result():
    return ProtocolResult.read(COMMITTED)


def test_differences_are_paired_per_replicate_and_checked_against_the_first_ci(result):
    table = protocol_comparison_table(result, result, "dual", "expert", ("dual", "expert"))
    rows = {row[0]: row for row in table["rows"]}
    dual = [rep.scores["dual"]["aq_trans"] for rep in result.replicates]
    expert = [rep.scores["expert"]["aq_trans"] for rep in result.replicates]
    per_replicate = ", ".join(f"{e - d:+.3g}" for d, e in zip(dual, expert, strict=True))
    assert rows["AQ_trans"][5] == per_replicate
    low, high = result.summary["scores"]["dual"]["aq_trans"]["ci95"]
    expert_mean = sum(expert) / len(expert)
    assert rows["AQ_trans"][6] == ("yes" if low <= expert_mean <= high else "no")
    assert list(rows) == ["AQ_trans", "AQ_rot", "RQ_trans x 10^-3", "RQ_rot x 10^-3"]
    same = protocol_comparison_table(result, result, "dual", "dual", ("a", "b"))
    assert all(row[3] == "+0" and row[6] == "yes" for row in same["rows"])


def test_runs_of_other_replicates_or_without_the_strategy_are_refused(result):
    replicates = list(result.replicates)
    replicates[1] = dataclasses.replace(replicates[1], seed=replicates[1].seed + 10)
    other = dataclasses.replace(result, replicates=replicates)
    with pytest.raises(ValueError, match="ran different replicates"):
        protocol_comparison_table(result, other, "dual", "dual", ("a", "b"))
    with pytest.raises(ValueError, match=r"b: no strategy 'dual_ewc'"):
        protocol_comparison_table(result, result, "dual", "dual_ewc", ("a", "b"))
