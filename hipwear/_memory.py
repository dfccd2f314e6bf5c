"""Keep the resident memory of long runs near what they use (glibc's malloc only).

glibc raises its mmap threshold each time a large block allocated by mmap is freed (up to
32 MiB), after which blocks of that size come from the heap and freed ones stay resident.  A
gait cycle allocates and frees thousands of grid-sized arrays, sparse and dense factorisations,
so the heap grows far beyond what is alive.  Measured on a cold 129-node cycle: 3.30 GB resident
at its end while ``malloc_trim`` brings it back to 0.21 GB (the stored factorisations were
0.55 GB of it); with a fixed threshold of 128 KiB the peak is 1.62 GB and the cycle as fast.
A 257-node wear update peaked at 3.98 GB, and at 1.68 GB with the fixed threshold.

:func:`limit_heap_growth` fixes the threshold (``mallopt(M_MMAP_THRESHOLD, 128 KiB)``, which also
stops the dynamic adjustment).  It changes process-wide allocator settings, which is why only
the long-running solvers call it; elsewhere (not glibc, or ``MALLOC_MMAP_THRESHOLD_`` set by the
user) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os

__all__ = ["limit_heap_growth"]

log = logging.getLogger(__name__)

M_MMAP_THRESHOLD = -3  # glibc <malloc.h>
MMAP_THRESHOLD_BYTES = 128 * 1024

_done = False


def limit_heap_growth() -> bool:
    """Fix glibc's mmap threshold at 128 KiB once per process; return whether it is in effect."""
    global _done
    if _done:
        return True
    if "MALLOC_MMAP_THRESHOLD_" in os.environ:  # the user's own choice
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        mallopt = getattr(libc, "mallopt", None)
        ok = bool(mallopt is not None and mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1)
    except OSError:
        ok = False
    if not ok:
        log.debug("mallopt unavailable: the allocator's mmap threshold is left as it is")
    _done = ok
    return ok
