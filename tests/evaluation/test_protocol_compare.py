"""Two protocol runs compared on one strategy each, replicate by replicate."""

import dataclasses
from pathlib import Path

import pytest

from continual_slam.evaluation.protocol.compare import (
    SCORES,
    protocol_claims_table,
    protocol_comparison_table,
)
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


def test_the_claims_table_gives_each_runs_paired_differences_and_their_verdicts(result):
    table = protocol_claims_table([("a", result), ("b", result)])
    assert table["columns"][2:] == [
        "a: dual - baseline [95 % CI]",
        "a: verdict",
        "b: dual - baseline [95 % CI]",
        "b: verdict",
    ]
    rows = {(row[0], row[1]): row[2:] for row in table["rows"]}
    for (baseline, score), cells in rows.items():
        assert cells[:2] == cells[2:]  # the same run twice
        key, factor = next((k, f) for k, (label, f) in SCORES.items() if label == score)
        stored = result.summary["paired_differences"][baseline][key]
        low, high = (bound * factor for bound in stored["ci95"])
        assert cells[0].startswith(f"{stored['mean'] * factor:+.{3 if factor == 1 else 1}f} [")
        verdict = "dual better" if low > 0 else f"{baseline} better" if high < 0 else "not resolved"
        assert cells[1] == verdict
    assert ("fixed", "RQ_trans x 10^-3") not in rows  # fixed does not adapt: no RQ
    assert rows[("general", "AQ_trans")][1] == "dual better"
    assert rows[("expert", "AQ_trans")][1] == "not resolved"


def test_the_claims_table_says_equal_for_identical_scores_and_dashes_a_missing_strategy(result):
    reps = [
        dataclasses.replace(rep, scores={**rep.scores, "general": rep.scores["dual"]})
        for rep in result.replicates
    ]
    same = dataclasses.replace(result, replicates=reps)
    without_fixed = dataclasses.replace(
        result,
        strategies=[s for s in result.strategies if s != "fixed"],
        non_adapting_strategies=[],
    )
    rows = {
        (row[0], row[1]): row[2:]
        for row in protocol_claims_table([("a", same), ("b", without_fixed)])["rows"]
    }
    assert rows[("general", "AQ_trans")][1] == "equal"
    assert rows[("fixed", "AQ_trans")][2:] == ["--", "--"]
    other = dataclasses.replace(result, reference_strategy="expert")
    with pytest.raises(ValueError, match="different reference strategies"):
        protocol_claims_table([("a", result), ("b", other)])
    with pytest.raises(ValueError, match="its own label"):
        protocol_claims_table([("a", result), ("a", result)])
