"""hipwear._memory: returning freed heap memory to the OS in long runs."""

from __future__ import annotations

import os
import platform

from hipwear._memory import limit_heap_growth, trim_heap

GLIBC = platform.libc_ver()[0] == "glibc"


def test_heap_trim_runs_on_glibc() -> None:
    """On glibc ``malloc_trim`` is found and called; elsewhere a no-op."""
    assert trim_heap() == GLIBC


def test_mmap_threshold_is_fixed_once_unless_the_user_set_it() -> None:
    """On glibc the threshold is set (idempotent); a user's MALLOC_MMAP_THRESHOLD_ wins."""
    first = limit_heap_growth()
    assert limit_heap_growth() == first
    assert first == (GLIBC and "MALLOC_MMAP_THRESHOLD_" not in os.environ)
