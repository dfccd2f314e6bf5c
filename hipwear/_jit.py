"""The one place that configures numba for hipwear kernels.

``cache=True`` (compiled code persists across processes, next to the module or in
``NUMBA_CACHE_DIR``), ``nogil=True`` (a long kernel never blocks the dashboard's event loop,
dashboard-notes.md), and only the safe fastmath flags: no ``nnan``/``ninf``, because the NaN
checks and the cavitation logic rely on IEEE semantics.  ``parallel`` is never used: numba's
fallback threading layer is not thread-safe (dashboard-notes.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["jit", "jit_exact", "jit_inline"]

F = TypeVar("F", bound=Callable[..., Any])

_SAFE_FASTMATH = {"nsz", "arcp", "contract", "reassoc"}


def jit(func: F) -> F:
    """Compile ``func`` in nopython mode with hipwear's standard options."""
    # A numba Dispatcher is called like ``func``: keep its signature for the type checker.
    return cast(F, numba.njit(cache=True, nogil=True, fastmath=_SAFE_FASTMATH)(func))


def jit_inline(func: F) -> F:
    """As :func:`jit`, and inlined into every jitted caller at numba-IR level (small hot helpers)."""
    return cast(F, numba.njit(cache=True, nogil=True, fastmath=_SAFE_FASTMATH, inline="always")(func))


def jit_exact(func: F) -> F:
    """As :func:`jit` without fastmath: every operation in IEEE order.

    No fused multiply-adds and no reassociated sums, for kernels that replace NumPy or scipy code
    bit for bit.
    """
    return cast(F, numba.njit(cache=True, nogil=True)(func))
