"""Time a scene end's state save: `atomic_torch_save` (torch.save streamed into the temporary
file) against serialising into memory first and writing those bytes (the path before it).

    python scripts/benchmark_state_save.py [--strategy dual] [--folder /dev/shm] [--repeats 5]

The state is a freshly built strategy's (`tests.testing.engine.make_strategy`: the networks,
their optimisers, the buffer), as the job saves it after every scene. Both paths write the same
bytes (checked). Prints the median seconds of each and their ratio.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.testing, as the tests do
from tests.testing.engine import make_strategy  # noqa: E402

from continual_slam.atomic_io import atomic_torch_save, atomic_write_bytes  # noqa: E402


def _through_memory(path: Path, obj) -> None:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--strategy", default="dual")
    parser.add_argument("--folder", type=Path, default=Path(tempfile.gettempdir()))
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    state = {"strategy": make_strategy(args.strategy).state_dict()}
    folder = Path(tempfile.mkdtemp(dir=args.folder))
    paths = {"streamed": folder / "streamed.pt", "through_memory": folder / "memory.pt"}
    writers = {"streamed": atomic_torch_save, "through_memory": _through_memory}
    seconds: dict[str, list[float]] = {name: [] for name in writers}
    for _ in range(args.repeats):  # alternating, so both see the same machine
        for name, write in writers.items():
            started = time.perf_counter()
            write(paths[name], state)
            seconds[name].append(time.perf_counter() - started)
    digests = {hashlib.sha256(path.read_bytes()).hexdigest() for path in paths.values()}
    size_mb = paths["streamed"].stat().st_size / 1e6
    for path in paths.values():
        path.unlink()
    folder.rmdir()
    medians = {name: statistics.median(values) for name, values in seconds.items()}
    print(f"{args.strategy} state, {size_mb:.0f} MB, in {args.folder}, {args.repeats} repeats")
    for name, median in medians.items():
        print(f"  {name:15s} {median:.3f} s (median)")
    print(f"  through_memory / streamed: {medians['through_memory'] / medians['streamed']:.2f}")
    print(f"  same bytes: {len(digests) == 1}")
    return 0 if len(digests) == 1 else 1


if __name__ == "__main__":
    raise SystemExit(main())
