"""glibc's dynamic mmap threshold keeps freed tensors resident; the fixed one gives them back."""

import subprocess
import sys

import pytest

from continual_slam.allocator import _glibc

PROBE = """
import sys, torch
from continual_slam.allocator import fix_mmap_threshold

def resident_mib():
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * 4096 / 2**20

if sys.argv[1] == "fixed":
    assert fix_mmap_threshold(1 << 20)
warm = torch.ones(8 << 18)  # 8 MiB: mmapped; its free raises glibc's threshold above 4 MiB
del warm
kept, released = [], []
for _ in range(5):
    block = torch.ones(4 << 18)  # 4 MiB
    kept.append(torch.ones(1000))  # a small block allocated after it, as the next step's are
    before = resident_mib()
    del block
    released.append(before - resident_mib())
print(min(released))
"""


def _released_mib(mode: str) -> float:
    result = subprocess.run(
        [sys.executable, "-c", PROBE, mode],
        capture_output=True,
        text=True,
        check=True,
        env={"OMP_NUM_THREADS": "1", "PATH": ""},
    )
    return float(result.stdout.strip())


@pytest.mark.skipif(_glibc() is None, reason="glibc malloc only")
def test_a_fixed_mmap_threshold_gives_a_freed_tensor_back():
    assert _released_mib("default") < 1.0  # the 4 MiB stay resident: the creep soak.py saw
    assert _released_mib("fixed") >= 3.9
