"""The smoother's two-thread split (hipwear._parallel): same result as one thread, clear errors."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from typing import Any

import numpy as np
import pytest

from hipwear._parallel import run_pair, start, start_shared, thread_count
from hipwear.ehl import SteadyProblem, _coarse_solution, _prolong
from hipwear.errors import InvalidParameterError
from hipwear.multigrid import FASMultigrid
from hipwear.presets import get_preset


def test_thread_count_reads_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HIPWEAR_THREADS", "1")
    assert thread_count() == 1
    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    assert thread_count() == 2
    for bad in ("3", "0", "two"):
        monkeypatch.setenv("HIPWEAR_THREADS", bad)
        with pytest.raises(InvalidParameterError, match="HIPWEAR_THREADS must be 1 or 2"):
            thread_count()


_BLAS_THREADS = (
    "from threadpoolctl import threadpool_info\n"
    "print(max(i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'))"
)


def _blas_threads(code: str, **env: str) -> int:
    """The largest BLAS thread count a fresh interpreter has after ``code`` (the variables unset)."""
    clean = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    }
    out = subprocess.run(
        [sys.executable, "-c", code + "\n" + _BLAS_THREADS],
        env={**clean, **env},
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return int(out.stdout.strip())


def test_blas_runs_one_thread_also_when_numpy_was_imported_before_hipwear() -> None:
    """hipwear._threads: the variables act on BLAS libraries loaded after them; those NumPy and
    SciPy loaded before hipwear are set to one thread at import (session 34); a user's own
    count stands either way."""
    numpy_first = "import numpy, scipy.linalg"
    if (os.cpu_count() or 1) > 1:
        assert _blas_threads(numpy_first) > 1  # the case exists: one thread per core otherwise
    assert _blas_threads(numpy_first + "\nimport hipwear") == 1
    assert _blas_threads("import hipwear\nimport numpy, scipy.linalg") == 1
    assert _blas_threads(numpy_first + "\nimport hipwear", OPENBLAS_NUM_THREADS="2") == 2


def test_run_pair_runs_both_calls_and_raises_their_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    out = np.zeros(4)

    def put(k: int, value: float) -> None:
        if value < 0:
            raise ValueError("negative")
        out[k] = value

    run_pair(put, (0, 1.0), (3, 2.0))
    assert out.tolist() == [1.0, 0.0, 0.0, 2.0]
    with pytest.raises(ValueError, match="negative"):
        run_pair(put, (1, -1.0), (2, 5.0))
    assert out[2] == 5.0  # the other call still ran


def _finishes(target: Any, timeout: float = 60.0) -> bool:
    """Run ``target`` on a daemon thread; whether it returned within ``timeout`` s (a hang fails)."""
    done = threading.Event()

    def run() -> None:
        target()
        done.set()

    threading.Thread(target=run, daemon=True).start()
    return done.wait(timeout)


def test_a_pair_inside_a_pair_runs_without_waiting_on_the_busy_helper(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A call that splits its own work inside either half of a pair (the implicit wear update's
    solves, each with deformation FFTs in halves from 257 nodes) finishes, with every element
    written: the helper runs the pairs of its own half itself (it hung waiting on its own queue)."""
    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    out = np.zeros(8)
    names: list[str] = []

    def put(k: int, value: float) -> None:
        names.append(threading.current_thread().name)
        out[k] = value

    def outer(base: int) -> None:
        run_pair(put, (base, base + 1.0), (base + 1, base + 2.0))
        start(put, base + 2, base + 3.0).result()
        start_shared([lambda: put(base + 3, base + 4.0)], None).result()

    assert _finishes(lambda: run_pair(outer, (0,), (4,)))
    assert out.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    # the helper's half stayed on the helper, the caller's half on the caller
    assert sum(name.startswith("hipwear-smoother") for name in names) == 4


def test_two_threads_give_the_one_thread_cycle_bit_for_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    """The column blocks never touch the same nodes, so the threads cannot change a single bit.

    One V-cycle at 129 nodes (Head 28, CLI defaults) from the same start, with one and two threads.
    """
    params = get_preset("head28")
    params.numerics.grid = 129
    load, omega = np.array([0.0, 3000.0, 0.0]), np.array([2.0, 0.0, 0.0])
    prob = SteadyProblem(params, load, omega)
    start = _coarse_solution(prob, 1e-3, "multigrid")
    results = []
    for threads in ("1", "2"):
        monkeypatch.setenv("HIPWEAR_THREADS", threads)
        pressure, ecc = _prolong(start, prob)
        cycles = FASMultigrid(prob)
        cycles._sync()
        pressure, ecc = cycles.cycle(pressure, ecc)
        results.append((pressure, ecc))
    (p1, x1), (p2, x2) = results
    assert np.abs(p1 - _prolong(start, prob)[0]).max() > 0.0  # the cycle changed the start
    assert np.array_equal(p1, p2)
    assert np.array_equal(x1, x2)


def test_a_forked_child_gets_its_own_helper_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    """After fork the parent's pool thread does not exist in the child; run_pair must not hang."""
    import multiprocessing

    monkeypatch.setenv("HIPWEAR_THREADS", "2")
    run_pair(np.copyto, (np.zeros(2), 1.0), (np.zeros(2), 2.0))  # the parent's pool exists now
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:
        assert pool.apply_async(_pair_in_child).get(timeout=60) == [1.0, 0.0, 0.0, 2.0]


def _pair_in_child() -> list[float]:
    out = np.zeros(4)
    run_pair(out.__setitem__, (0, 1.0), (3, 2.0))
    return out.tolist()


@pytest.mark.parametrize("threads", ["1", "2"])
def test_start_returns_the_result_and_raises_its_error(monkeypatch: pytest.MonkeyPatch, threads: str) -> None:
    monkeypatch.setenv("HIPWEAR_THREADS", threads)

    def square(x: np.ndarray) -> np.ndarray:
        if np.any(x < 0):
            raise ValueError("negative")
        return x * x

    np.testing.assert_array_equal(start(square, np.arange(3.0)).result(), [0.0, 1.0, 4.0])
    pending = start(square, -np.ones(2))  # the error comes with the result, on either path
    with pytest.raises(ValueError, match="negative"):
        pending.result()


@pytest.mark.parametrize("threads", ["1", "2"])
def test_shared_tasks_run_once_each_and_raise_their_errors(
    monkeypatch: pytest.MonkeyPatch, threads: str
) -> None:
    """start_shared: every task runs exactly once (on the helper or in result()), result() returns
    the value they wrote, and a task's exception is raised by result()."""
    monkeypatch.setenv("HIPWEAR_THREADS", threads)
    out = np.zeros(12)
    runs = np.zeros(12, dtype=int)

    def put(k: int) -> None:
        runs[k] += 1
        out[k] = float(np.sum(np.arange(20000) % (k + 2)))  # some work per task

    tasks = [lambda k=k: put(k) for k in range(12)]
    future = start_shared(tasks, out)
    assert future.result() is out
    assert runs.tolist() == [1] * 12
    assert out.tolist() == [float(np.sum(np.arange(20000) % (k + 2))) for k in range(12)]

    def fail() -> None:
        raise ValueError("task failed")

    failing = start_shared([fail, *tasks[:2]], out)  # the error waits for result()
    with pytest.raises(ValueError, match="task failed"):
        failing.result()
