"""Two independent halves of a computation on the machine's two cores.

Used by the dense-window preconditioner's build (:func:`start_shared`: its dense elastic block,
shared by both threads; then :func:`start`: the far field's sparse factorisation beside the window's
LU, :mod:`hipwear.schur`), the FAS multigrid's sweeps and band sweeps
(:mod:`hipwear.multigrid`), the deformation FFT from 257 nodes
(:class:`hipwear.elasticity.ElasticKernel`), the row-scaling diagonal from 257 nodes and the
Jacobian's triplets from 1000 fluid rows (:class:`hipwear.reynolds.ReynoldsOperator`).

numba's ``parallel`` mode is not used (its fallback threading layer is not thread-safe, see
:mod:`hipwear._jit`); the kernels are ``nogil``, so two Python threads run them at the same time.
The work split is part of the algorithm, not of the threading: :func:`run_pair` runs the same two
calls one after the other when ``HIPWEAR_THREADS=1`` is set (or on a one-core machine), with
bit-identical results, because the callers give it halves that never read what the other writes.

Measured (session 10, 257 nodes, 2-core machine): one Gauss-Seidel sweep 24 ms sequential,
14.5 ms split over two threads.  ``scipy.fft``'s own ``workers=2`` was slower than one worker at
65-513 nodes (0.18 -> 0.46 ms at 65, 4.2 -> 5.4 ms at 257), so each FFT axis pass is split here
into two halves instead.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from functools import cache
from typing import Any

from .errors import InvalidParameterError

__all__ = ["run_pair", "single_thread", "start", "start_shared", "thread_count"]

_POOL: ThreadPoolExecutor | None = None
_LOCK = threading.Lock()


_LOCAL = threading.local()  # .single: this thread runs its pairs itself (:func:`single_thread`)


@contextmanager
def single_thread() -> Iterator[None]:
    """Run this thread's pairs and started work on this thread only while the block runs.

    For work that has the other core busy already (the second half of a split gait-cycle pass in
    a worker process, :mod:`hipwear.cycle_worker`); the results are the same (module docstring).
    """
    before = getattr(_LOCAL, "single", False)
    _LOCAL.single = True
    try:
        yield
    finally:
        _LOCAL.single = before


def thread_count() -> int:
    """Return the threads the smoother may use: ``HIPWEAR_THREADS`` (1 or 2), else 2 on 2+ cores.

    1 inside :func:`single_thread`.
    """
    if getattr(_LOCAL, "single", False):
        return 1
    raw = os.environ.get("HIPWEAR_THREADS")
    if raw is None:
        return 2 if _cores() >= 2 else 1
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value not in (1, 2):
        raise InvalidParameterError(f"HIPWEAR_THREADS must be 1 or 2, got {raw!r}")
    return value


@cache
def _cores() -> int:
    return os.cpu_count() or 1


def _mark_helper() -> None:
    """Mark the helper thread: it runs the pairs of its own work itself, never waiting on its own queue."""
    _LOCAL.single = True


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="hipwear-smoother", initializer=_mark_helper
            )
        return _POOL


def _forget_pool_after_fork() -> None:
    """Drop the pool in a forked child (it has no helper thread; multiprocessing sweeps)."""
    global _POOL, _LOCK
    _POOL = None
    _LOCK = threading.Lock()


os.register_at_fork(after_in_child=_forget_pool_after_fork)


def run_pair(func: Callable[..., Any], first: tuple[Any, ...], second: tuple[Any, ...]) -> None:
    """Run ``func(*first)`` on the helper thread and ``func(*second)`` here; wait for both.

    The two calls must not touch the same array elements (the caller's split guarantees it); an
    exception in either is raised here once both have finished.

    Pairs inside the pair (a call that itself splits its work, e.g. a deformation FFT from 257
    nodes inside one of the implicit wear update's solves) run on the thread that meets them,
    the halves one after the other (the same bits): the helper thread never waits for work queued
    behind its own (session 36's implicit update hung there at 257 nodes), and this thread's half
    does not queue behind the helper's.
    """
    if thread_count() < 2:
        func(*first)
        func(*second)
        return
    future = _pool().submit(func, *first)
    try:
        with single_thread():
            func(*second)
    finally:
        future.result()


class _Done:
    """Work already done (:func:`start` or :func:`start_shared` on one thread): its value or its error."""

    def __init__(self, value: Any = None, error: BaseException | None = None) -> None:
        self._value, self._error = value, error

    def result(self) -> Any:
        if self._error is not None:
            raise self._error
        return self._value


def start(func: Callable[..., Any], *args: Any) -> Any:
    """Start ``func(*args)`` on the helper thread; return an object whose ``result()`` waits for it.

    The helper takes it after the work queued before it (a :func:`start_shared` caller's tasks).
    With one thread (``HIPWEAR_THREADS=1``, one core) the call is made here at once.  Either way
    ``result()`` returns its value or raises its exception; the caller must not touch what
    ``func`` writes before then.
    """
    if thread_count() < 2:
        try:
            return _Done(func(*args))
        except Exception as exc:  # raised by result(), as from the helper thread
            return _Done(error=exc)
    return _pool().submit(func, *args)


class _SharedTasks:
    """Independent tasks taken in order by the helper thread and, from ``result()``, the caller."""

    def __init__(self, tasks: list[Callable[[], None]], value: Any) -> None:
        self._tasks = tasks
        self._value = value
        self._next = 0
        self._lock = threading.Lock()
        self._helper: Any = None

    def _claim(self) -> Callable[[], None] | None:
        with self._lock:
            if self._next >= len(self._tasks):
                return None
            task = self._tasks[self._next]
            self._next += 1
            return task

    def run(self) -> None:
        """Run tasks until none is left unclaimed."""
        while (task := self._claim()) is not None:
            task()

    def result(self) -> Any:
        """Run the tasks still unclaimed here, wait for the helper's, return the value."""
        try:
            self.run()
        finally:
            if self._helper is not None:
                self._helper.result()  # its exception, if any, is raised here
        return self._value


def start_shared(tasks: list[Callable[[], None]], value: Any) -> Any:
    """Start independent ``tasks`` on the helper thread; ``result()`` shares the rest and returns ``value``.

    The caller does its own work meanwhile; its ``result()`` call then takes the tasks the helper
    has not started (each task is run once, by one thread), waits for the helper's last one and
    returns ``value`` (what the tasks write: each must write its own part of it, so the result does
    not depend on which thread ran which task).  With one thread all tasks run here at once.
    """
    shared = _SharedTasks(tasks, value)
    if thread_count() < 2:
        try:
            shared.run()
        except Exception as exc:  # raised by result(), as from the helper thread
            return _Done(error=exc)
        return _Done(value)
    shared._helper = _pool().submit(shared.run)
    return shared
