"""Shared test data of the evaluation tests: a complete protocol.json content."""

from __future__ import annotations

from continual_slam.evaluation.protocol.result import PROTOCOL_FORMAT


def protocol_content(**fields) -> dict:
    """A protocol.json content with every key run_protocol writes (no strategies, no replicates,
    made-up provenance), `fields` replacing any of them."""
    content = {
        "format": PROTOCOL_FORMAT,
        "git": {"commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False},
        "command": "python train.py experiment=protocol_smoke",
        "pretraining": "c",
        "replicates_vary": "seed",
        "replicate_pretraining": False,
        "segment_lengths_m": [1.0],
        "update_cycles": 5,
        "strategies": [],
        "reference_strategy": "dual",
        "non_adapting_strategies": [],
        "aq_streams": [],
        "rq_pairs": [],
        "table_rows": [],
        "pretrained_weights": None,
        "replicates": [],
        "ablation": None,
        "depth_forgetting": None,
        "runs": [],
        "config": {},
        "summary": {"scores": {}, "paired_differences": {}},
        "wall_seconds": 1.0,
        "pretraining_seconds": 0.5,
        "compute_seconds": 3.0,
        "elapsed_seconds": 2.5,
    }
    unknown = set(fields) - set(content)
    assert not unknown, f"not a protocol.json key: {unknown}"
    return {**content, **fields}
