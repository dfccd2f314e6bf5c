"""The second half of a split pass in a second process (:mod:`hipwear.cycle_split`).

Python runs one thread of Python code at a time, and a late time step is mostly short compiled
kernels between Python glue (65 nodes: one Newton iteration, ~2 ms), so the two halves of a pass
run in two processes, not two threads.  :class:`ProcessHalves` starts one worker process per
:class:`hipwear.Simulation` (a fresh interpreter: nothing of this process's threads or main script is
inherited), which
builds its own :class:`~hipwear.transient.CycleSolver` for the same problem (the elastic kernel
sent, not rebuilt) and keeps its own stored preconditioners for its steps, as
:class:`~hipwear.cycle_split.LocalHalves` does in process; each job carries the wear depths, from
which the worker samples the wear gap of its steps itself (:class:`WearGap`, the same arithmetic
as the simulation's).  The worker runs its kernels on one thread (``HIPWEAR_THREADS=1``: the other
core is this process's), which changes no result (:mod:`hipwear._parallel`).

The worker ends when its pipe closes: when the simulation is collected or closed, or when this
process dies (a killed run leaves no worker behind).  A worker that died is reported as a
:class:`~hipwear.errors.ConvergenceError` of the pass (the simulation keeps its results so far).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from .cycle_split import HalfJob, HalfSolver, LocalHalves
from .ehl import MEMORY_GRID_LIMIT, SteadyResult
from .errors import ConvergenceError, InvalidParameterError
from .gait import GaitProfile
from .grid import CupGrid, FloatArray
from .params import HipParams
from .transient import CycleSolver
from .wear import HeadGrid, WearState
from .wear_sampling import SamplingPlans

__all__ = ["ProcessHalves", "WearGap", "WorkerSpec", "half_solver", "main"]

log = logging.getLogger(__name__)

DepthSource = Callable[[], "tuple[FloatArray, FloatArray] | None"]


class WearGap:
    """The wear gap ``d_c + d_h(Q(t)^T r_hat)`` (m) at time t of the cycle, model.md section 2.

    Each time's gap is sampled once per geometry (:meth:`reset` after an update) and, up to
    ``MEMORY_GRID_LIMIT`` nodes (``keep``), kept read-only for the steps that need it again (a
    second pass); zero before any wear (``worn`` False).  A cycle's gaps are 100 grid-sized
    arrays: 53 MB at 257 nodes, where sampling one takes about 3.4 ms against a step's 250 ms.
    """

    def __init__(self, state: WearState, profile: GaitProfile, plans: SamplingPlans) -> None:
        self.state = state
        self.profile = profile
        self.plans = plans
        self.keep = state.cup_grid.n <= MEMORY_GRID_LIMIT
        self.worn = False
        self._gaps: dict[float, FloatArray] = {}

    def reset(self) -> None:
        """Forget the sampled gaps (the depths changed)."""
        self._gaps.clear()

    def __call__(self, t: float) -> FloatArray:
        """Return the gap (m, read-only) at time ``t`` (s) within the cycle."""
        if not self.worn:
            return np.zeros(self.state.cup_grid.shape)
        gap = self._gaps.get(t)
        if gap is None:
            gap = self.state.depth_on_cup(self.profile.rotation(t), plans=self.plans)
            gap.setflags(write=False)
            if self.keep:
                self._gaps[t] = gap
        return gap


@dataclass(frozen=True)
class WorkerSpec:
    """What the worker builds its solver from (all picklable).

    ``params`` is the cycle solver's own (tolerances applied), ``kernel`` its elastic kernel,
    ``memory_budget_mb`` its memory's bound and ``sampling_budget_mb`` the simulation's bound on
    kept sampling plans.
    """

    params: dict[str, Any]
    profile: GaitProfile
    n_steps: int
    kinematics: str
    kernel: Any
    memory_budget_mb: float
    sampling_budget_mb: float


def main() -> None:
    """Serve jobs on the socket whose descriptor is ``sys.argv[1]`` (the worker process's entry).

    Ctrl-C is the caller's to handle (it ends the worker by closing the pipe).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(int(sys.argv[1]))
    try:
        spec = conn.recv()
    except (EOFError, OSError):
        return
    _serve(conn, spec)


def _serve(conn: Connection, spec: WorkerSpec) -> None:
    """Run the worker's loop: solve each job received, send back (sequence, "ok" | "error", payload)."""
    solver = CycleSolver(
        HipParams.from_dict(spec.params),
        spec.profile,
        spec.n_steps,
        spec.kinematics,
        step_tolerance=None,
        load_tolerance=None,
        max_step_iterations=None,
        kernel=spec.kernel,
        memory_budget_mb=spec.memory_budget_mb,
    )
    grid = solver.grid
    head = HeadGrid.matching(grid)
    gap = WearGap(WearState(grid, head), spec.profile, SamplingPlans(grid, head, spec.sampling_budget_mb))
    solver.gap = gap
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        seq, job, depths = message
        try:
            gap.reset()
            gap.worn = depths is not None
            if depths is not None:
                gap.state.cup_depth[...] = depths[0]
                gap.state.head_depth[...] = depths[1]
            if job.clear_memory:
                solver.memory.clear()
            job = replace(
                job,
                previous=replace(job.previous, grid=grid),
                guesses=tuple(replace(g, grid=grid) for g in job.guesses),
                before=None if job.before is None else replace(job.before, grid=grid),
            )
            reply: tuple[int, str, Any] = (seq, "ok", job.solve(solver))
        except ConvergenceError as exc:
            reply = (seq, "error", str(exc))
        except Exception as exc:  # reported to the caller, which raises it
            reply = (seq, "failed", f"{type(exc).__name__}: {exc}")
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return


def _regrid(results: list[SteadyResult], grid: CupGrid) -> list[SteadyResult]:
    """Return results that came from another process on this process's grid object, read-only."""
    out = []
    for r in results:
        for arr in (r.pressure, r.film):
            arr.setflags(write=False)
        out.append(replace(r, grid=grid))
    return out


def _stop(conn: Connection, process: subprocess.Popen[bytes]) -> None:
    try:
        conn.send(None)
    except (BrokenPipeError, OSError):
        pass
    conn.close()
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


class ProcessHalves:
    """Solves the second halves of split passes in a worker process (module docstring).

    Parameters
    ----------
    solver : CycleSolver
        The simulation's cycle solver (the worker builds the same one).
    depths : callable
        ``depths()`` -> the simulation's wear depths (cup, head; m) or None before any wear:
        each job sends them.
    sampling_budget_mb : float
        The simulation's bound on kept sampling plans (:class:`~hipwear.wear_sampling.SamplingPlans`).
    """

    def __init__(self, solver: CycleSolver, depths: DepthSource, sampling_budget_mb: float) -> None:
        self.solver = solver
        self.depths = depths
        self.concurrent = True
        self._spec = WorkerSpec(
            params=solver.params.to_dict(),
            profile=solver.profile,
            n_steps=solver.n_steps,
            kinematics=solver.kinematics,
            kernel=solver.problem.kernel,
            memory_budget_mb=solver.memory.budget_bytes / 1e6,
            sampling_budget_mb=sampling_budget_mb,
        )
        self._conn: Connection | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._seq = 0
        self._pending: int | None = None  # the job begun and not yet finished
        self._sending: threading.Thread | None = None  # the spec on its way (prepare)
        self._send_error: BaseException | None = None

    def prepare(self) -> None:
        """Start the worker ahead of its first job, without waiting for it (no-op once started).

        The new interpreter imports hipwear and builds its solver while the caller goes on (its
        start blocked the first split pass for 0.65-0.73 s at 65 nodes, session 33); the first
        :meth:`start` waits for the spec to be received.
        """
        if self._conn is None:
            try:
                self._start_worker(wait=False)
            except ConvergenceError as exc:  # the first job tries again and reports it
                log.info("%s", exc)

    def _start_worker(self, wait: bool = True) -> Connection:
        # a fresh interpreter (not multiprocessing's spawn, which re-imports the caller's main
        # script: a script without a __main__ guard would run again in the worker)
        ours, theirs = socket.socketpair()
        env = os.environ | {"HIPWEAR_THREADS": "1"}
        entry = "from hipwear.cycle_worker import main; main()"
        command = [sys.executable, "-c", entry, str(theirs.fileno())]
        try:
            process = subprocess.Popen(
                command, pass_fds=(theirs.fileno(),), env=env, stdin=subprocess.DEVNULL
            )
        except OSError as exc:
            ours.close()
            raise ConvergenceError(
                f"could not start the half-cycle worker process ({exc}); HIPWEAR_PROCESSES=1 solves "
                "both halves in this process (the same results)"
            ) from exc
        finally:
            theirs.close()
        conn = Connection(ours.detach())
        self._conn, self._process = conn, process
        weakref.finalize(self, _stop, conn, process)
        log.info("started the half-cycle worker (pid %s)", process.pid)
        # the spec (with the elastic kernel) fills the socket's buffer: its send returns once the
        # new interpreter has imported hipwear and reads it (about 0.7 s)
        if wait:
            self._send_spec(conn)
            self._spec_sent()
        else:
            self._sending = threading.Thread(
                target=self._send_spec, args=(conn,), name="hipwear-worker-start", daemon=True
            )
            self._sending.start()
        return conn

    def _send_spec(self, conn: Connection) -> None:
        try:
            conn.send(self._spec)
        except BaseException as exc:  # raised by the next start()
            self._send_error = exc

    def _spec_sent(self) -> None:
        """Wait for the spec sent by :meth:`prepare`; raise if the worker did not take it."""
        if self._sending is not None:
            self._sending.join()
            self._sending = None
        error, self._send_error = self._send_error, None
        if error is not None:
            raise self._died() from error

    def start(self, job: HalfJob) -> None:
        """Send ``job`` to the worker (started here unless :meth:`prepare` started it)."""
        if self._pending is not None:  # a job abandoned by an error here: its reply is dropped
            self._receive(self._pending)
        conn = self._conn if self._conn is not None else self._start_worker()
        self._spec_sent()
        self._seq += 1
        try:
            conn.send((self._seq, job, self.depths()))
        except (BrokenPipeError, OSError) as exc:
            raise self._died() from exc
        self._pending = self._seq

    def finish(self) -> list[SteadyResult]:
        """Return the results of the job sent last (raises the worker's ConvergenceError)."""
        if self._pending is None:
            raise RuntimeError("ProcessHalves.finish() without a job started")
        status, payload = self._receive(self._pending)
        if status == "ok":
            return _regrid(payload, self.solver.grid)
        if status == "error":
            raise ConvergenceError(payload)
        raise ConvergenceError(f"the half-cycle worker failed: {payload}")

    def _receive(self, seq: int) -> tuple[str, Any]:
        assert self._conn is not None
        try:
            while True:
                got, status, payload = self._conn.recv()
                if got == seq:
                    self._pending = None
                    return status, payload
        except (EOFError, OSError) as exc:
            self._pending = None
            raise self._died() from exc

    def _died(self) -> ConvergenceError:
        process = self._process
        code = None
        if process is not None:
            try:
                code = process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                process.kill()
                code = process.wait()
        self._conn = self._process = None
        return ConvergenceError(f"the half-cycle worker process ended unexpectedly (exit code {code})")

    def close(self) -> None:
        """End the worker (a later job starts a new one, with nothing stored)."""
        if self._sending is not None:
            self._sending.join()
            self._sending = None
        self._send_error = None
        if self._conn is not None and self._process is not None:
            _stop(self._conn, self._process)
        self._conn = self._process = None
        self._pending = None


def half_solver(solver: CycleSolver, depths: DepthSource, sampling_budget_mb: float) -> HalfSolver:
    """Return where a simulation's split passes solve their second half.

    A worker process (:class:`ProcessHalves`) from 65 nodes on a machine with two or more cores
    unless ``HIPWEAR_PROCESSES=1`` is set; else this process (:class:`LocalHalves`).  The
    results are the same (:mod:`hipwear.cycle_split`).
    """
    raw = os.environ.get("HIPWEAR_PROCESSES", "")
    if raw not in ("", "1", "2"):
        raise InvalidParameterError(f"HIPWEAR_PROCESSES must be 1 or 2, got {raw!r}")
    processes = int(raw) if raw else (2 if (os.cpu_count() or 1) >= 2 and solver.grid.n >= 65 else 1)
    if processes == 2:
        return ProcessHalves(solver, depths, sampling_budget_mb)
    return LocalHalves(solver, solver.memory.budget_bytes / 1e6)
