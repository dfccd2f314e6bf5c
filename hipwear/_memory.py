"""Keep the resident memory of long runs near what they use (glibc's malloc only).

glibc raises its mmap threshold each time a large block allocated by mmap is freed (up to
32 MiB), after which blocks of that size come from the heap, and freed heap memory stays
resident until ``malloc_trim``.  A gait cycle allocates and frees thousands of grid-sized
arrays and sparse and dense factorisations, so the heap grows far beyond what is alive.
Measured on a cold 129-node cycle (65-node cycles first, then 129): 3.30 GB resident at its
end, 0.21 GB after ``malloc_trim`` (the stored factorisations were 0.55 GB of it); a 257-node
wear update peaked at 3.98 GB.

:func:`limit_heap_growth` fixes the threshold at 4 MiB (``mallopt(M_MMAP_THRESHOLD)``, which also
stops the dynamic adjustment): factorisations and dense blocks are mmapped and go back to the OS
when freed, while grid-sized arrays (0.5 MB at 257 nodes, 2 MB for its FFTs) stay on the fast
heap.  :func:`trim_heap` returns the free heap pages; :class:`hipwear.transient.CycleSolver`
calls the first once and the second after every time step (1.7 s in 400 steps of a 175 s run),
or on grids up to 65 nodes after every eighth (a trim there costs 0.7-0.9 ms, 3 % of a step).
Measured peaks of that 129-node cycle: 3.30 GB (neither), 2.83 GB (trim only), 2.09 GB (4 MiB
only), **1.85 GB (both)**, 1.61 GB with a 128 KiB threshold, which however slowed the 257-node
steady solve by 40-55 % (every grid-sized temporary an mmap with page faults; 4 MiB: no change,
9.7-10.3 against 9.9 s on a loaded machine).  A threshold the user sets (``MALLOC_MMAP_THRESHOLD_``)
is left alone; elsewhere than glibc both calls do nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from typing import Any

__all__ = ["limit_heap_growth", "trim_heap"]

M_MMAP_THRESHOLD = -3  # glibc <malloc.h>
MMAP_THRESHOLD_BYTES = 4 * 1024 * 1024


def _libc() -> Any:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    has_both = libc is not None and hasattr(libc, "malloc_trim") and hasattr(libc, "mallopt")
    return libc if has_both else None


_LIBC = _libc()
_limited = False


def limit_heap_growth() -> bool:
    """Fix glibc's mmap threshold at 4 MiB once per process; return whether it is in effect."""
    global _limited
    if _limited:
        return True
    if _LIBC is None or "MALLOC_MMAP_THRESHOLD_" in os.environ:
        return False
    _limited = _LIBC.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    return _limited


def trim_heap() -> bool:
    """Return free heap memory to the OS (``malloc_trim(0)``); whether anything could be done."""
    if _LIBC is None:
        return False
    _LIBC.malloc_trim(0)
    return True
