"""The results file of a running simulation, rewritten after every update on a forked process.

``hipwear run`` rewrites its results file after every geometry update
(:func:`hipwear.results.write_results`: the whole history to a temporary file, fsync, rename).
At 65 nodes that write takes 0.08-0.15 s (10 to 150 updates; xarray's encoding, netCDF-C and the
fsync), about 16 s of a 15-MC run whose late updates take 0.7-1 s each (session 28).
:class:`ResultsWriter` takes it off the march: each write runs in a child process forked after the
update (a copy-on-write snapshot of the simulation, so the march goes on at once on the other
core), and the next write, or :meth:`ResultsWriter.close`, first waits for the one in flight.
The file is the same as a direct :func:`~hipwear.results.write_results` call.

What a failure loses stays as before: the file is replaced atomically, so it always holds a
complete earlier state.  After Ctrl-C or a failed update the caller closes the writer, which
waits for the write in flight (the child ignores SIGINT), so the file holds every finished
update.  A SIGKILL of the run kills the child too (Linux: ``PR_SET_PDEATHSIG``), and the file
then lacks the update whose write was in flight, as a direct write killed mid-way would.

Without ``os.fork`` (not POSIX), on one core or with ``HIPWEAR_THREADS=1`` the writes are
direct.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ._parallel import thread_count
from .errors import ResultsFileError
from .results import write_results

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["ResultsWriter"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_MESSAGE_MAX = 4000  # bytes of a failed child's error message passed back


class ResultsWriter:
    """Rewrite one results file after each update, in the background where the machine allows.

    Parameters
    ----------
    path : str or Path
        The results file (checked by :func:`hipwear.results.check_writable` beforehand).
    background : bool, optional
        Write on a forked child process; default: where ``os.fork`` exists and
        :func:`hipwear._parallel.thread_count` is 2 (two cores, ``HIPWEAR_THREADS`` not 1).

    Use as a context manager, or call :meth:`close` at the end: it waits for the last write.
    """

    def __init__(self, path: str | Path, background: bool | None = None) -> None:
        self.path = Path(path)
        if background is None:
            background = hasattr(os, "fork") and thread_count() == 2
        self.background = bool(background)
        self._child: tuple[int, int] | None = None  # (pid, read end of its error pipe)

    def submit(self, sim: Simulation) -> None:
        """Write ``sim``'s results (every finished update) to the file.

        In the background it returns once the child is forked, after the previous write has
        finished.

        Raises
        ------
        ResultsFileError
            This write (direct) or the previous one (background) failed.
        """
        self.wait()
        if not self.background:
            write_results(sim, self.path)
            return
        read, write = os.pipe()
        parent = os.getpid()
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            pid = os.fork()
        except OSError:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            os.close(read)
            os.close(write)
            write_results(sim, self.path)  # no process to spare: write here
            return
        if pid == 0:  # the child: write, report a failure through the pipe, exit
            code = 1
            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the run; this finishes
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                os.close(read)
                _die_with_parent(parent)
                write_results(sim, self.path)
                code = 0
            except BaseException as exc:  # anything goes back to the parent as text
                try:
                    os.write(write, str(exc).encode("utf-8", "replace")[:_MESSAGE_MAX])
                except OSError:
                    pass
            finally:
                os._exit(code)
        os.close(write)
        self._child = (pid, read)  # before SIGINT is let through: close() then waits for it
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    def wait(self) -> None:
        """Wait for the write in flight, if any.

        Raises
        ------
        ResultsFileError
            That write failed (its message, or the child's exit status).
        """
        if self._child is None:
            return
        pid, read = self._child
        self._child = None
        try:
            chunks = []
            while chunk := os.read(read, _MESSAGE_MAX):
                chunks.append(chunk)
        finally:
            os.close(read)
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            message = b"".join(chunks).decode("utf-8", "replace").strip()
            if not message:
                message = f"the writer process ended with status {os.waitstatus_to_exitcode(status)}"
            if not message.startswith("cannot write"):
                message = f"{self.path}: {message}"
            raise ResultsFileError(message)

    def close(self) -> None:
        """Wait for the last write (see :meth:`wait`)."""
        self.wait()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _die_with_parent(parent: int) -> None:
    """Have this (child) process killed when its parent ``parent`` dies (Linux; elsewhere nothing)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
