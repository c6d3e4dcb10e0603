"""Keeping a long run's resident memory flat under glibc's malloc (Linux).

CPU tensors are malloc'ed. glibc serves a block of at least M_MMAP_THRESHOLD bytes (128 KiB at
start) with its own mmap and unmaps it on free, but after each such free it raises the threshold
to that block's size (up to 32 MiB). From then on the online step's multi-megabyte tensors come
from the heap, and freed heap pages below a live block are not given back: the resident set
creeps by tens of MB per scene although no tensor or object is retained (scripts/soak.py).
`release_free_heap` gives the free heap pages back (malloc_trim), e.g. after each scene: the job
does that by default. `fix_mmap_threshold` pins the threshold, which stops the raise, but every
large tensor then costs an mmap and its page faults, so steps with large tensors run slower
(scripts/soak.py measures the resident memory; docs/faults.md describes both settings).
Elsewhere than glibc both do nothing.
"""

from __future__ import annotations

import ctypes
import logging

log = logging.getLogger(__name__)

#: mallopt's parameter number for the mmap threshold (glibc malloc.h)
M_MMAP_THRESHOLD = -3


def _glibc() -> ctypes.CDLL | None:
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt, libc.malloc_trim  # noqa: B018 (glibc has both; musl and others may not)
    except (OSError, AttributeError):
        return None
    return libc


def fix_mmap_threshold(threshold_bytes: int = 1 << 20) -> bool:
    """Serve every block of at least `threshold_bytes` by mmap, for the rest of the process;
    returns whether glibc took the setting."""
    libc = _glibc()
    if libc is None:
        return False
    taken = bool(libc.mallopt(M_MMAP_THRESHOLD, int(threshold_bytes)))
    if not taken:
        log.warning("glibc refused mallopt(M_MMAP_THRESHOLD, %d)", threshold_bytes)
    return taken


def release_free_heap() -> bool:
    """Return free heap pages to the system (glibc malloc_trim(0)); whether any were."""
    libc = _glibc()
    return False if libc is None else bool(libc.malloc_trim(0))
