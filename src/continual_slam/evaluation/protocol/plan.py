"""Which streams the protocol needs and which runs produce them, sharing common prefixes.

A stream is a tuple of scene names, pre-training data first: ("c", "k1", "r1"). The streams of
one strategy form a prefix tree rooted at the pre-training data; a run deploys the scenes along
one unbranched path of that tree, starting from the state saved at the path's first node (a
fresh, pre-trained start at the root) and saving its state where the tree branches or ends. So
every scene of every needed stream is deployed exactly once per strategy.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence, Set
from dataclasses import dataclass

from continual_slam.evaluation.continual_metrics import (
    Stream,
    adaptation_streams,
    format_stream,
    retention_pairs,
)


@dataclass(frozen=True)
class ProtocolStreams:
    """The AQ set, the RQ (stream, reference) pairs and every stream the tables show, in order."""

    aq_streams: list[Stream]
    rq_pairs: list[tuple[Stream, Stream]]

    @property
    def table_streams(self) -> list[tuple[Stream, str]]:
        """(stream, used for) rows of the error table, each once: AQ streams by length, then by
        their last scene (the paper's c -> k1, c -> r1, c -> r1 -> k1, c -> k1 -> r1), RQ streams,
        RQ references."""
        rows: dict[Stream, list[str]] = {}
        scene_order = {s[1]: i for i, s in enumerate(self.aq_streams) if len(s) == 2}
        aq = sorted(self.aq_streams, key=lambda s: (len(s), scene_order[s[-1]]))
        labelled = [(s, "AQ") for s in aq]
        labelled += [(s, "RQ") for s, _ in self.rq_pairs]
        labelled += [(r, "RQ reference") for _, r in self.rq_pairs]
        for stream, label in labelled:
            labels = rows.setdefault(stream, [])
            if label not in labels:
                labels.append(label)
        return [(stream, ", ".join(labels)) for stream, labels in rows.items()]


def protocol_streams(
    pretrain: str,
    adaptation_scenes: Sequence[str],
    retention_sequence: Sequence[str],
    environment_of: Mapping[str, str],
) -> ProtocolStreams:
    """The paper's AQ set over `adaptation_scenes` (one per environment) and RQ pairs over the
    prefixes of `pretrain -> retention_sequence` (see continual_metrics)."""
    environments = [environment_of[name] for name in adaptation_scenes]
    if len(set(environments)) != len(environments):
        raise ValueError(
            f"protocol.adaptation_scenes {list(adaptation_scenes)} must hold one scene per "
            f"environment, got environments {environments}"
        )
    pairs = retention_pairs((pretrain, *retention_sequence), environment_of)
    if not pairs:
        raise ValueError(
            f"protocol.retention_sequence {list(retention_sequence)} never returns to an "
            "environment after another one: it gives no RQ pair"
        )
    return ProtocolStreams(adaptation_streams(pretrain, list(adaptation_scenes)), pairs)


@dataclass(frozen=True)
class PlannedRun:
    """One call of run_adaptation: `scenes` deployed in order after the stream `start`.

    start == (pretrain,) is a fresh start (pre-trained weights, seeded buffer); otherwise the run
    continues from the state saved by the run that ended at `start`.
    """

    start: Stream
    scenes: tuple[str, ...]

    @property
    def end(self) -> Stream:
        return (*self.start, *self.scenes)

    @property
    def streams(self) -> list[Stream]:
        """The stream completed after each of the run's scenes."""
        return [(*self.start, *self.scenes[: i + 1]) for i in range(len(self.scenes))]

    @property
    def is_fresh(self) -> bool:
        return len(self.start) == 1

    @property
    def name(self) -> str:
        """A folder name for the run: its end stream without the pre-training data."""
        return "-".join(self.end[1:])


def plan_runs(streams: Iterable[Stream]) -> list[PlannedRun]:
    """The runs that produce every stream (and its prefixes) once, parents before children.

    Runs end exactly at the tree's branch points and leaves, so a run's saved state is the one
    its child runs need.
    """
    streams = list(dict.fromkeys(tuple(s) for s in streams))
    if not streams:
        return []
    roots = {stream[0] for stream in streams}
    if len(roots) != 1 or any(len(stream) < 2 for stream in streams):
        raise ValueError(
            "every stream needs the same pre-training data first and at least one scene, got "
            + "; ".join(format_stream(s) for s in streams)
        )
    children: dict[Stream, list[Stream]] = {}
    for stream in streams:
        for end in range(2, len(stream) + 1):
            siblings = children.setdefault(stream[: end - 1], [])
            if stream[:end] not in siblings:
                siblings.append(stream[:end])
    runs: list[PlannedRun] = []
    pending = [(roots.pop(),)]
    while pending:
        start = pending.pop(0)
        for child in children.get(start, []):
            node = child
            while len(children.get(node, [])) == 1:
                node = children[node][0]
            runs.append(PlannedRun(start, node[len(start) :]))
            if node in children:
                pending.append(node)
    return runs


def states_no_longer_needed(runs: Sequence[PlannedRun], finished: Set[Stream]) -> list[Stream]:
    """The end streams of the finished runs whose saved state no unfinished run of `runs`
    continues from (`finished`: the end streams of the runs done so far)."""
    pending_starts = {run.start for run in runs if run.end not in finished}
    return [run.end for run in runs if run.end in finished and run.end not in pending_starts]


def longest_stream(streams: Iterable[Stream]) -> Stream:
    """The longest of `streams` (the first listed where several are as long). Over the protocol's
    main streams it is the one that deploys every deployment scene in order, the paper's
    c -> k1 -> r1 -> k2 -> r2."""
    streams = [tuple(stream) for stream in streams]
    if not streams:
        raise ValueError("no streams to choose the longest from")
    return max(streams, key=len)


def run_chain(runs: Sequence[PlannedRun], stream: Stream) -> list[PlannedRun]:
    """The runs of `runs` (a plan_runs plan) that deploy `stream`'s scenes, the fresh one first,
    each continuing from the state of the one before; the last may deploy scenes beyond
    `stream`. ValueError where the plan does not deploy all of `stream`."""
    stream = tuple(stream)
    position, chain = stream[:1], []
    while len(position) < len(stream):
        following = stream[: len(position) + 1]
        run = next(
            (r for r in runs if r.start == position and r.end[: len(following)] == following), None
        )
        covered = None if run is None else min(len(run.end), len(stream))
        if run is None or run.end[:covered] != stream[:covered]:
            raise ValueError(
                f"no planned run continues {format_stream(position)} along the stream "
                f"{format_stream(stream)}"
            )
        chain.append(run)
        position = stream[:covered]
    return chain
