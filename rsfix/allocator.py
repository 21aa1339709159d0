"""Process-wide memory-allocator setting for rsfix's own processes (the CLI applies it).

The optimised CPU path allocates and frees a few hundred MB of temporaries per frame pair
(feature maps, cost volumes, splat tiles). glibc malloc serves each buffer above its mmap
threshold (at most 32 MiB, adjusted at run time) with a fresh ``mmap`` and returns it to the
system on ``free``, so every pair page-faults its memory in again and the kernel zeroes
it. Keeping freed memory in the process removes that work: on this project's AMX CPU,
640x480 bf16 SUNet pass, 1 thread, 0.74-0.76 s -> 0.66-0.68 s per pair, minor page faults
per pair 8,500-24,000 -> 0 (docs/performance.md). Peak memory is unchanged (the same
buffers are reused), but the process no longer shrinks after a peak.

Library code must not change a host application's allocator, so nothing in rsfix calls
this on import: :func:`rsfix.cli.main.run` does, and an application embedding rsfix may.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD = -1  # glibc mallopt parameters (malloc.h)
M_MMAP_THRESHOLD = -3
KEEP_BYTES = 1 << 30
MMAP_THRESHOLD_MAX = 32 << 20  # the largest mmap threshold every 64-bit glibc accepts


def retain_freed_memory() -> bool:
    """Ask glibc malloc to keep freed memory for reuse instead of unmapping / trimming it.

    Returns True when applied; False where it does not apply (not Linux, not glibc, or
    glibc refused), in which case nothing changed.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and other libcs have no mallopt
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    # Older glibc refuses mmap thresholds above 32 MiB (HEAP_MAX_SIZE / 2): then use that.
    mmap_ok = bool(mallopt(M_MMAP_THRESHOLD, KEEP_BYTES)) or bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX))
    return mmap_ok and bool(mallopt(M_TRIM_THRESHOLD, KEEP_BYTES))
