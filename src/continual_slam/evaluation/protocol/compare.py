"""Protocol runs compared. Two runs on one strategy each, replicate by replicate (e.g. the exact
step against a preset of approximations): AQ and RQ of both, their paired differences, and
whether the second's mean lies within the first's 95 % interval. Several runs on the paper's
claim (e.g. two scene lengths): the reference strategy minus each baseline in each run."""

from __future__ import annotations

from continual_slam.evaluation.protocol.report import (
    AQ_FORMAT,
    RQ_FORMAT,
    RQ_SCALE,
    SCORE_LABELS,
    SCORE_NAMES,
)
from continual_slam.evaluation.protocol.result import ProtocolResult
from continual_slam.evaluation.statistics import PairedDifference, paired_difference, summarize

#: protocol.json score keys, their labels and the factor they are shown with (the report's)
SCORES = {
    name: (SCORE_LABELS[name], RQ_SCALE if name.startswith("rq") else 1.0) for name in SCORE_NAMES
}


def _replicate_keys(result: ProtocolResult) -> list[tuple]:
    """What makes replicates comparable: each one's seed and scene instances."""
    return [
        (rep.seed, tuple(sorted((n, s["scene_name"]) for n, s in rep.scenes.items())))
        for rep in result.replicates
    ]


def _scores(result: ProtocolResult, strategy: str, label: str) -> dict[str, list[float | None]]:
    if strategy not in result.strategies:
        raise ValueError(f"{label}: no strategy {strategy!r} (it ran {result.strategies})")
    return {
        key: [None if (s := rep.scores[strategy]) is None else s[key] for rep in result.replicates]
        for key in SCORES
    }


def _text(values: list[float | None], factor: float) -> str:
    summary = summarize(values)
    if summary.n == 0:
        return "--"
    if summary.n < 2:
        return f"{summary.mean * factor:.3g} (1 run)"
    low, high = (bound * factor for bound in summary.ci95)
    return f"{summary.mean * factor:.3g} ± {summary.std * factor:.2g} [{low:.3g}, {high:.3g}]"


def protocol_comparison_table(
    first: ProtocolResult,
    second: ProtocolResult,
    strategy_first: str,
    strategy_second: str,
    labels: tuple[str, str],
) -> dict:
    """The table.json content comparing `strategy_second` of protocol run `second` with
    `strategy_first` of `first`. Raises ValueError unless both ran the same replicates
    (seeds and scene instances) and both strategies."""
    if _replicate_keys(first) != _replicate_keys(second):
        raise ValueError(
            f"{labels[0]} and {labels[1]} ran different replicates (seeds or scene instances)"
        )
    a = _scores(first, strategy_first, labels[0])
    b = _scores(second, strategy_second, labels[1])
    rows = []
    for key, (name, factor) in SCORES.items():
        difference = paired_difference(b[key], a[key])
        summary_a, summary_b = summarize(a[key]), summarize(b[key])
        interval = difference.summary.ci95
        inside = (
            "--"
            if summary_a.ci95 is None or summary_b.n == 0
            else ("yes" if summary_a.ci95[0] <= summary_b.mean <= summary_a.ci95[1] else "no")
        )
        rows.append(
            [
                name,
                _text(a[key], factor),
                _text(b[key], factor),
                "--" if difference.summary.n == 0 else f"{difference.summary.mean * factor:+.3g}",
                "--"
                if interval is None
                else f"[{interval[0] * factor:+.3g}, {interval[1] * factor:+.3g}]",
                ", ".join(f"{d * factor:+.3g}" for d in difference.differences),
                inside,
            ]
        )
    count = len(first.replicates)
    return {
        "title": f"{labels[1]} against {labels[0]}",
        "columns": [
            "Score",
            f"{labels[0]}: mean ± std [95 % CI]",
            f"{labels[1]}: mean ± std [95 % CI]",
            f"{labels[1]} - {labels[0]}",
            "95 % CI of the difference",
            "per replicate",
            f"{labels[1]}'s mean within {labels[0]}'s CI",
        ],
        "rows": rows,
        "formats": {},
        "notes": [
            f"{count} replicates, paired by seed and scene instances; higher is better; "
            "95 % CI: Student t over the replicates.",
        ],
    }


def _verdict(difference: PairedDifference, reference: str, baseline: str) -> str:
    """Which side the paired 95 % interval puts the strategies on."""
    interval = difference.summary.ci95
    if all(d == 0 for d in difference.differences):
        return "equal"
    if interval is None:
        return "1 run"
    if interval[0] > 0:
        return f"{reference} better"
    if interval[1] < 0:
        return f"{baseline} better"
    return "not resolved"


def _claim_cells(result: ProtocolResult, baseline: str, key: str, factor: float) -> list[str]:
    """`reference - baseline` over the replicates of one result, and its verdict."""
    if baseline not in result.strategies or (
        key.startswith("rq") and baseline in result.non_adapting_strategies
    ):
        return ["--", "--"]
    reference = result.reference_strategy
    a, b = _scores(result, reference, reference), _scores(result, baseline, baseline)
    difference = paired_difference(a[key], b[key])
    if difference.summary.n == 0:
        return ["--", "--"]
    fmt = "+" + (RQ_FORMAT if key.startswith("rq") else AQ_FORMAT)  # as the report's tables
    text = format(difference.summary.mean * factor, fmt)
    if difference.summary.ci95 is not None:
        low, high = (bound * factor for bound in difference.summary.ci95)
        text += f" [{low:{fmt}}, {high:{fmt}}]"
    return [text, _verdict(difference, reference, baseline)]


def protocol_claims_table(results: list[tuple[str, ProtocolResult]]) -> dict:
    """The table.json content setting the paper's claim side by side over protocol results
    (e.g. two scene lengths): per baseline and score, the reference strategy minus the baseline
    paired per replicate with its 95 % interval, and whether the interval excludes zero.
    `results`: (label, result) pairs, distinct labels, all with the same reference strategy
    (ValueError otherwise); the baselines in the first result's order, then any others'."""
    labels = [label for label, _ in results]
    if len(set(labels)) != len(labels):
        raise ValueError(f"each result needs its own label (they name its columns): {labels}")
    references = {result.reference_strategy for _, result in results}
    if len(references) != 1:
        raise ValueError(f"the results compare different reference strategies: {references}")
    reference = references.pop()
    baselines: list[str] = []
    for _, result in results:
        baselines += [s for s in result.strategies if s != reference and s not in baselines]
    rows = []
    for baseline in baselines:
        for key, (name, factor) in SCORES.items():
            cells = [
                c for _, result in results for c in _claim_cells(result, baseline, key, factor)
            ]
            if any(cell != "--" for cell in cells):  # a score no run has for it: no row
                rows.append([baseline, name, *cells])
    columns = ["Baseline", "Score"]
    for label, _ in results:
        columns += [f"{label}: {reference} - baseline [95 % CI]", f"{label}: verdict"]
    counts = ", ".join(f"{label}: {len(result.replicates)}" for label, result in results)
    return {
        "title": f"{reference} against each baseline, " + " and ".join(labels),
        "columns": columns,
        "rows": rows,
        "formats": {},
        "notes": [
            f"{reference} minus the baseline, paired replicate by replicate (replicates: "
            f"{counts}); positive: {reference} scores higher (better). Verdict: which side the "
            "95 % interval (Student t over the paired differences) lies on; not resolved where "
            "it spans zero.",
        ],
    }
