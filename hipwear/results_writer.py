"""The results file of a running simulation, written after every update on a helper thread.

``hipwear run`` writes its results file after every geometry update.  :class:`ResultsWriter`
takes the update's results from the simulation on the caller's thread
(:meth:`hipwear.results.ResultsUpdate.of`: the new ``cycle`` rows, the restart state, copies
where the simulation changes arrays in place) and writes them on a helper thread
(:func:`hipwear.results.commit_results`: a copy of the file with the new rows appended, fsync,
rename), while the march goes on; the next write, or :meth:`ResultsWriter.close`, first waits
for the one in flight.  The file is the same as a direct :func:`~hipwear.results.write_results`
of the whole history.  The writer's first write in a process is a full one, or, for a resumed
run (``written``: the updates the file holds), an append after the updates the file holds (the
updates the resumed run repeats are not written again: it repeats them exactly); each later one
appends to the file it wrote last.  At 257 nodes, 15 MC, a full write stacks the whole history
(150 updates' maps, about 0.6 GB): resuming such a file for two updates peaked at 2.50 GB
resident with a full first write and at 1.87 GB with the append (65.7 against 73.8 s wall;
session 33).

Where the time goes (65 nodes, 150 updates, session 31): taking the results about 1 ms; on the
helper thread the copy about 9 ms of CPU, the appending about 10 ms, and the fsync and rename
about 15 ms of waiting (a full write of the 37 MB history took 50-70 ms, and in session 30 the
forked process that wrote it cost the march as much as writing on its own thread).  netCDF-C
releases the GIL while it writes.

What a failure loses stays as before: the file is replaced atomically, so it always holds a
complete earlier state.  After Ctrl-C or a failed update the caller closes the writer, which
waits for the write in flight, so the file holds every finished update.  A SIGKILL of the run
ends the thread too, and the file then lacks the update whose write was in flight, as a direct
write killed mid-way would; the temporary file it leaves is removed by the next write.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import ResultsFileError
from .results import ResultsUpdate, commit_results

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["ResultsWriter"]


class ResultsWriter:
    """Write one results file after each update, on a helper thread by default.

    Parameters
    ----------
    path : str or Path
        The results file (checked by :func:`hipwear.results.check_writable` beforehand).
    background : bool, optional
        Write on a helper thread (default True); False: :meth:`submit` writes before it returns.
    written : int, optional
        Updates the file holds already, of the run the simulation continues (``hipwear run
        --resume``: :attr:`hipwear.Simulation.file_history`).  Until the simulation has more,
        :meth:`submit` writes nothing; the first write then appends after them (or rewrites the
        file in full where it is not that run's file, :func:`hipwear.results.commit_results`).
        0 (default): the first write is a full one.

    Use as a context manager, or call :meth:`close` at the end: it waits for the last write.
    """

    def __init__(self, path: str | Path, background: bool = True, written: int = 0) -> None:
        if int(written) != written or written < 0:
            raise ValueError(f"written must be a whole number of updates >= 0, got {written!r}")
        self.path = Path(path)
        self.background = bool(background)
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._written = int(written)  # updates in the file as this writer knows it (the next write appends)
        self._pending = self._written  # updates the write in flight puts there

    def submit(self, sim: Simulation) -> None:
        """Write ``sim``'s results (every finished update) to the file.

        In the background it returns once the results are taken (about 1 ms at 65 nodes), after
        the previous write has finished.

        Raises
        ------
        ResultsFileError
            This write (direct) or the previous one (background) failed.
        """
        self.wait()
        if len(sim.history) <= self._written:
            return  # a resumed run's repeated updates: the file holds them already
        update = ResultsUpdate.of(sim, self._written)
        self._pending = len(sim.history)
        if not self.background:
            commit_results(update, self.path)
            self._written = self._pending
            return
        self._thread = threading.Thread(
            target=self._commit, args=(update,), name="hipwear-results-writer", daemon=True
        )
        self._thread.start()

    def _commit(self, update: ResultsUpdate) -> None:
        try:
            commit_results(update, self.path)
        except BaseException as exc:  # anything goes back to the caller's thread
            self._error = exc

    def wait(self) -> None:
        """Wait for the write in flight, if any.

        Raises
        ------
        ResultsFileError
            That write failed.
        """
        if self._thread is None:
            return
        self._thread.join()  # a Ctrl-C here leaves it in flight: close() then waits again
        self._thread = None
        error, self._error = self._error, None
        if error is not None:
            if isinstance(error, ResultsFileError):
                raise error
            raise ResultsFileError(f"{self.path}: the results write failed: {error}") from error
        self._written = self._pending

    def close(self) -> None:
        """Wait for the last write (see :meth:`wait`)."""
        self.wait()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
