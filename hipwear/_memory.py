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
calls the first once and the second at the end of every gait cycle.
Measured peaks of that 129-node cycle (session 7): 3.30 GB (neither), 2.83 GB (trim only), 2.09 GB
(4 MiB only), **1.85 GB (both, a trim after every step)**, 1.61 GB with a 128 KiB threshold, which
however slowed the 257-node steady solve by 40-55 % (every grid-sized temporary an mmap with page
faults; 4 MiB: no change, 9.7-10.3 against 9.9 s on a loaded machine).  A trim after every step
made the next step fault its heap pages in again: a 15 MC run at 129 nodes spent 1426 of its
5620 CPU seconds in the kernel (289 million minor page faults).  Once per cycle instead (session
14, 129 nodes, cold start and 2 wear updates): updates 2-3 44.5 against 53.6 s, system time 13.9
against 24.2 s, peak resident memory 1.48 against 1.44 GB; at 65 nodes (a trim every 8 steps
before) 27.2-27.6 against 27.4-28.2 s for updates 2-10.  (With a 256 MiB threshold, trimmed once
per update or never: 42.4 and 39.5 s, but 1.62 and 1.60 GB.)  A threshold the user sets
(``MALLOC_MMAP_THRESHOLD_``) is left alone; elsewhere than glibc both calls do nothing.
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
