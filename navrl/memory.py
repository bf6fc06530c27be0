"""Allocator tuning for glibc: keep freed NumPy temporaries in the heap.

On these VMs, temporaries above glibc's mmap threshold (~128 KiB) are returned to the OS on
free and page-faulted back on the next operation, which can halve the speed of a batched step
(`python benchmarks/sim_speed.py` times each configuration with and without it). Raising the mmap and trim thresholds keeps them in the heap. This is
process-wide, so only entry points (the CLI, benchmarks) call it; elsewhere it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False


def tune_malloc(mmap_threshold: int = 256 << 20, trim_threshold: int = 1 << 30) -> bool:
    """Raise glibc's mmap and trim thresholds; True when applied (glibc only)."""
    global _done
    if _done:
        return True
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = bool(mallopt(_M_MMAP_THRESHOLD, mmap_threshold)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, trim_threshold))
    _done = ok
    return ok
