"""Adaptation quality (AQ) and retention quality (RQ): "Continual SLAM", ISRR 2022, Sec. 3.

A stream is the tuple of scene names a model was deployed on, pre-training data first, e.g.
("c", "k1", "r1", "k2"); its base metric M is measured on its last scene. M is a remapped KITTI
error in [0, 1], higher is better:

    t_hat = max(0, 1 - t_err / 100)   with t_err in %
    r_hat = 1 - r_err / 180           with r_err in deg/100 m

The paper's text gives r_err in deg/m, but its Table 3 follows from Table 2's deg/100 m values.

    AQ = 1/|D| sum_{d in D} M_d                    (D: adaptation_streams)
    RQ = 1/|D| sum_{d in D} (M_d - M_{d without}) (D: retention_pairs)
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence

Stream = tuple[str, ...]


def remap_t_err(t_err_percent: float) -> float:
    """t_hat = max(0, 1 - t_err / 100) for t_err in %."""
    return max(0.0, 1.0 - t_err_percent / 100.0)


def remap_r_err(r_err_deg_per_100m: float) -> float:
    """r_hat = 1 - r_err / 180 for r_err in deg/100 m."""
    return 1.0 - r_err_deg_per_100m / 180.0


def format_stream(stream: Stream) -> str:
    """("c", "k1") -> "c -> k1"."""
    return " -> ".join(stream)


def adaptation_streams(pretrain: str, scenes: Sequence[str]) -> list[Stream]:
    """The AQ set D: pretrain followed by every ordering of every non-empty subset of scenes.

    scenes holds one fixed scene per environment; for (a, b) this is the paper's
    D = {p -> a, p -> b, p -> a -> b, p -> b -> a}:

        >>> [format_stream(stream) for stream in adaptation_streams("c", ["k", "r"])]
        ['c -> k', 'c -> r', 'c -> k -> r', 'c -> r -> k']
    """
    return [
        (pretrain, *order)
        for size in range(1, len(scenes) + 1)
        for order in itertools.permutations(scenes, size)
    ]


def retention_pairs(
    sequence: Stream, environment_of: Mapping[str, str]
) -> list[tuple[Stream, Stream]]:
    """The RQ set D as (stream, reference) pairs over the prefixes of the deployment sequence.

    A prefix belongs to D where its last scene's environment was deployed in before, with scenes
    of other environments in between; its reference drops those in-between scenes. For
    (p, a1, b1, a2, b2) this gives the paper's RQ equation: (p a1 b1 a2, p a1 a2) and
    (p a1 b1 a2 b2, p a1 b1 b2). The paper's D lists prefixes only, so other subsequences are not
    considered. The pre-training data (sequence[0]) is not a deployment and never counts as a
    visit.
    """
    pairs = []
    for end in range(2, len(sequence)):
        environment = environment_of[sequence[end]]
        visits = [j for j in range(1, end) if environment_of[sequence[j]] == environment]
        if visits and visits[-1] < end - 1:
            previous = visits[-1]
            pairs.append((sequence[: end + 1], (*sequence[: previous + 1], sequence[end])))
    return pairs


def _metric_of(metric: Mapping[Stream, float], stream: Stream) -> float:
    if stream not in metric:
        raise ValueError(f"no result for the stream {format_stream(stream)}")
    return metric[stream]


def adaptation_quality(metric: Mapping[Stream, float], streams: Iterable[Stream]) -> float:
    """AQ: the mean of the base metric (in [0, 1]) over the streams of D."""
    values = [_metric_of(metric, stream) for stream in streams]
    if not values:
        raise ValueError("AQ needs at least one stream")
    return sum(values) / len(values)


def retention_quality(
    metric: Mapping[Stream, float], pairs: Iterable[tuple[Stream, Stream]]
) -> float:
    """RQ: the mean over the pairs of D of M(stream) - M(reference)."""
    differences = [
        _metric_of(metric, stream) - _metric_of(metric, reference) for stream, reference in pairs
    ]
    if not differences:
        raise ValueError("RQ needs at least one (stream, reference) pair")
    return sum(differences) / len(differences)


def continual_scores(
    errors: Mapping[Stream, tuple[float, float]],
    aq_streams: Iterable[Stream],
    rq_pairs: Iterable[tuple[Stream, Stream]],
) -> dict[str, float]:
    """aq_trans, aq_rot, rq_trans, rq_rot from (t_err %, r_err deg/100 m) per stream."""
    aq_streams, rq_pairs = list(aq_streams), list(rq_pairs)
    t_hat = {stream: remap_t_err(t) for stream, (t, _) in errors.items()}
    r_hat = {stream: remap_r_err(r) for stream, (_, r) in errors.items()}
    return {
        "aq_trans": adaptation_quality(t_hat, aq_streams),
        "aq_rot": adaptation_quality(r_hat, aq_streams),
        "rq_trans": retention_quality(t_hat, rq_pairs),
        "rq_rot": retention_quality(r_hat, rq_pairs),
    }
