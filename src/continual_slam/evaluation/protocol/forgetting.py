"""Depth forgetting over the protocol: per strategy and replicate the accuracy matrix of one
stream (the longest, c -> k1 -> r1 -> k2 -> r2 in the paper's protocol), its BWT / FWT and their
statistics over the replicates.

The protocol deploys that stream as a chain of runs (plan.run_chain), each with its own
summary.json and its own `depth_forgetting` (continual_slam.evaluation.depth_forgetting: a
"start" row, then one row per scene it deployed). A run continued from another's state scores
its start row with the parent's final networks, so that row repeats the parent's last one: the
stream's matrix is the first run's rows, then every continued run's rows without its start row,
and BWT / FWT are computed again on the whole matrix, with the first run's start row trained on
the pre-training environments and every scene's row on its own environment.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from continual_slam.evaluation.continual_metrics import Stream
from continual_slam.evaluation.depth_forgetting import backward_transfer, forward_transfer
from continual_slam.evaluation.protocol.replicates import summary_record

#: the errors of summary.json's rows (`depth_<error>`) that protocol.json summarises; a1 is an
#: accuracy (higher is better), the others errors
ERRORS = ("abs_rel", "a1", "median_scaled_abs_rel", "median_scaled_a1")
#: the learner a table shows for a strategy with several: the one whose weights carry over from
#: scene to scene (dual's generalizer; its expert restarts from it at every scene)
KEPT_LEARNER = "generalizer"


def kept_learner(learners: Sequence[str]) -> str:
    """KEPT_LEARNER where the strategy has it, else its first learner (the only one of the
    single-network strategies)."""
    if not learners:
        raise ValueError("a strategy without learners")
    return KEPT_LEARNER if KEPT_LEARNER in learners else learners[0]


def assemble_stream(sections: Sequence[Mapping], sources: Sequence[str], scenes: int) -> dict:
    """One stream's accuracy matrices from the `depth_forgetting` of each run of its chain.

    sections: the runs' summary.json `depth_forgetting`, in the chain's order; sources: each
    run's name for the record and the errors (its folder); scenes: the stream's scene count
    (the last run may deploy more: its rows beyond are left out). Returns {"runs", "after" (each
    row's scene folder), "row_environments", "environments", "learners": {learner: {error:
    {"matrix" (None where unscored), "bwt", "fwt"}}}}."""
    if not sections or len(sections) != len(sources):
        raise ValueError(f"{len(sections)} depth-forgetting sections for the runs {list(sources)}")
    environments = list(sections[0]["environments"])
    rows: list[Mapping] = []
    for index, (section, source) in enumerate(zip(sections, sources, strict=True)):
        if list(section["environments"]) != environments:
            raise ValueError(
                f"{source}: held-out environments {list(section['environments'])}, but "
                f"{sources[0]} has {environments}: the runs of one stream must share them"
            )
        own = list(section["rows"])
        if not own or own[0]["after"] != "start":
            raise ValueError(f"{source}: its depth-forgetting rows do not begin with the start row")
        rows += own if index == 0 else own[1:]
    if len(rows) < scenes + 1:
        raise ValueError(
            f"the runs {list(sources)} hold {len(rows)} depth-forgetting rows, the stream needs "
            f"{scenes + 1} (its start and {scenes} scenes)"
        )
    rows = rows[: scenes + 1]
    row_environments = [list(row["trained"]) for row in rows]
    learners = {}
    for learner in rows[0]["scores"]:
        learners[learner] = {}
        for error in ERRORS:
            matrix = np.array(
                [
                    [
                        _nan(
                            row["scores"]
                            .get(learner, {})
                            .get(environment, {})
                            .get(f"depth_{error}")
                        )
                        for environment in environments
                    ]
                    for row in rows
                ],
                np.float64,
            ).reshape(len(rows), len(environments))
            learners[learner][error] = {
                "matrix": [
                    [None if not np.isfinite(v) else float(v) for v in row] for row in matrix
                ],
                "bwt": backward_transfer(matrix, environments, row_environments),
                "fwt": forward_transfer(matrix, environments, row_environments),
            }
    return {
        "runs": list(sources),
        "after": [str(row["after"]) for row in rows],
        "row_environments": row_environments,
        "environments": environments,
        "learners": learners,
    }


def forgetting_section(
    stream: Stream,
    strategies: Sequence[str],
    per_replicate: Sequence[Mapping[str, Mapping | None]],
    replicate_indices: Sequence[int],
) -> dict | None:
    """protocol.json's `depth_forgetting`: per strategy, learner and error the matrix of every
    replicate and the statistics (summary_record) of its BWT, FWT and last row per environment
    over the replicates. per_replicate[r][strategy]: assemble_stream's record, or None where a
    run of the chain has no depth forgetting. None where no strategy of any replicate has one."""
    assembled = [record for replicate in per_replicate for record in replicate.values() if record]
    if not assembled:
        return None
    environments = assembled[0]["environments"]
    for record in assembled:
        if record["environments"] != environments:
            raise ValueError(
                f"the runs {record['runs']} have held-out environments {record['environments']}, "
                f"others {environments}: every replicate and strategy must share them"
            )
    out: dict = {
        "stream": list(stream),
        "rows": ["start", *stream[1:]],
        "environments": list(environments),
        "errors": list(ERRORS),
        "replicates": list(replicate_indices),
        "strategies": {},
    }
    for strategy in strategies:
        records = [replicate.get(strategy) for replicate in per_replicate]
        if not any(records):
            continue
        learner_names = list(
            dict.fromkeys(name for record in records if record for name in record["learners"])
        )
        learners = {}
        for learner in learner_names:
            learners[learner] = {}
            for error in ERRORS:
                found = [
                    None
                    if not record or learner not in record["learners"]
                    else record["learners"][learner][error]
                    for record in records
                ]
                matrices = [None if f is None else f["matrix"] for f in found]
                learners[learner][error] = {
                    "matrices": matrices,
                    "bwt": summary_record([None if f is None else f["bwt"] for f in found]),
                    "fwt": summary_record([None if f is None else f["fwt"] for f in found]),
                    "last_row": {
                        environment: summary_record(
                            [None if m is None else m[-1][column] for m in matrices]
                        )
                        for column, environment in enumerate(environments)
                    },
                }
        out["strategies"][strategy] = {
            "kept_learner": kept_learner(learner_names),
            "runs": [None if not r else r["runs"] for r in records],
            "after": [None if not r else r["after"] for r in records],
            "row_environments": [None if not r else r["row_environments"] for r in records],
            "learners": learners,
        }
    return out


def _nan(value: float | None) -> float:
    return np.nan if value is None else float(value)
