"""How long a run took when its work was done in several calls and in parallel jobs: each call
kept as a span (when it ended, Unix time, and how long it took), and the time the spans cover
together, overlaps counted once."""

from __future__ import annotations

from collections.abc import Iterable, Mapping


def call_span(call: Mapping) -> tuple[float, float]:
    """(start, end) in Unix seconds of a call record {"ended_unix", "seconds"}."""
    end = float(call["ended_unix"])
    return end - float(call["seconds"]), end


def covered_seconds(spans: Iterable[tuple[float, float]]) -> float:
    """The length of the union of (start, end) spans: parallel work counted once, the gaps
    between calls not at all."""
    total, reach = 0.0, float("-inf")
    for start, end in sorted(spans):
        if end <= reach:
            continue
        total += end - max(start, reach)
        reach = end
    return total
