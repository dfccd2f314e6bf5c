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

The previous version kept (session 41): copying the whole file for every write grows with the
history (129 nodes, 15 MC: 146 MB, the copy 236 ms of a 349 ms write at the end) and took CPU
time and memory bandwidth from the march on both cores (late updates resumed at 15 MC, with the
writer against without: about 15 % longer at 65 nodes, 7 % at 129).  So from its third write on
the writer does not copy: the file's previous version is kept under a hidden name beside it (a
hard link to the file made just before it is replaced, then renamed), and each write appends the
updates since that version to it in place, fsyncs it and renames it over the file, while the
version it replaces becomes the kept one.  The restart variables are written only where they
changed since the kept version (within a preconditioner lineage they do not:
:meth:`hipwear.results.ResultsUpdate.same_restart`).  The file at the path is replaced
atomically as before.  A reader that opened the file before the write that replaced it still
holds the kept version, so the write appends in place only where the kernel grants a write
lease on it (no other open file, :func:`_unshared`); otherwise, or where the append fails, the
kept file is removed (the reader keeps what it opened: it is never written again) and the write
copies the file as before.  :meth:`ResultsWriter.close` removes the kept file.  The first two
writes copy as before (the file there may not be this writer's), and where the folder takes no
hard links or the system no leases every write does.  Fresh 15 MC 65-node runs, alternating
with the copying writer: 90.2 and 92.9 s against 111.4 and 98.8 s; per write at 129 nodes
(resumed at 15 MC) the writer thread's CPU 99-149 against 203-359 ms, the march waiting for it
4.6-6.5 against 30-83 ms (docs/performance-log.md, session 41).

What a failure loses stays as before: the file is replaced atomically, so it always holds a
complete earlier state.  After Ctrl-C or a failed update the caller closes the writer, which
waits for the write in flight, so the file holds every finished update.  A SIGKILL of the run
ends the thread too, and the file then lacks the update whose write was in flight, as a direct
write killed mid-way would; the temporary files it leaves (the kept version among them) are
removed by the next run's first write.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ResultsFileError
from .results import ResultsUpdate, remove_stale_files, temporary_file, write_into

if TYPE_CHECKING:
    from .simulation import Simulation

__all__ = ["ResultsWriter"]


@dataclass(frozen=True)
class _Version:
    """A version of the results file that this writer wrote: what it holds, and which file it is.

    Not the arrays: at 257 nodes a version's restart variables are 160 MB.
    """

    updates: int  # the updates it holds
    restart_source: Any  # ResultsUpdate.restart_source of its restart variables
    inode: tuple[int, int] | None  # (st_dev, st_ino) of the file, where known


def _inode(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _unshared(path: Path) -> bool:
    """Whether no open file refers to ``path``'s file but this check's own (Linux: a write lease).

    The kernel grants a write lease only where no other file descriptor, in any process, has the
    file open: a reader that opened the file while it was the results file (before the write
    that replaced it) still holds it, and it must not change under that reader.  False where
    that cannot be told (no leases on this system or file system): the write then copies.
    """
    try:
        import fcntl  # POSIX only
    except ImportError:
        return False
    try:
        fd = os.open(path, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.fcntl(fd, fcntl.F_SETLEASE, fcntl.F_WRLCK)
    except (OSError, AttributeError):  # another open file, or no leases here
        return False
    else:
        fcntl.fcntl(fd, fcntl.F_SETLEASE, fcntl.F_UNLCK)
        return True
    finally:
        os.close(fd)


def _commit(
    update: ResultsUpdate, target: Path, current: _Version | None, kept: tuple[Path, _Version] | None
) -> tuple[_Version, tuple[Path, _Version] | None]:
    """Write ``update`` to ``target`` atomically; return the file's new version and the one kept.

    ``current``: what this writer wrote at ``target`` last (kept after this write where the file
    there is still that one); ``kept``: the version before it (path, version), which this write
    appends to in place where ``update`` starts after the updates it holds and no reader has it
    open (:func:`_unshared`); else, or where that append fails, the kept file is removed (a
    reader keeps what it opened) and the write copies the file (module docstring).
    """
    remove_stale_files(target)
    dest = temporary_file(target)
    link = temporary_file(target, "link")
    replaced = False
    try:
        appended = False
        if kept is not None:
            if update.written == kept[1].updates and _unshared(kept[0]):
                unchanged: frozenset[str] = frozenset()
                if update.same_restart(kept[1].restart_source):
                    unchanged = frozenset(name for name in update.fixed if name.startswith("restart_"))
                appended = write_into(update, kept[0], kept[0], unchanged, None, False)
            if appended:
                dest = kept[0]
            else:  # never written again in full: a reader may hold it
                kept[0].unlink(missing_ok=True)
        if not appended:
            holds = current.updates if current is not None else None
            write_into(update, target, dest, frozenset(), holds)
        with open(dest, "rb") as fh:
            os.fsync(fh.fileno())
        linked = False
        if current is not None and current.inode is not None and _inode(target) == current.inode:
            try:  # the version about to be replaced stays, as the next write's start
                os.link(target, link)
                linked = True
            except OSError:  # no hard links in this folder: every write copies
                pass
        os.replace(dest, target)
        replaced = True
        version = _Version(len(update.history), update.restart_source, _inode(target))
        if not linked or current is None:
            return version, None
        kept_path = temporary_file(target, "kept")
        try:
            os.replace(link, kept_path)
        except OSError:
            return version, None
        return version, (kept_path, current)
    except OSError as exc:
        raise ResultsFileError(f"cannot write results to {target}: {exc}") from exc
    finally:
        # a failed write's file (the kept version, where it was written into: dropped), and a
        # link that was not renamed
        if not replaced:
            dest.unlink(missing_ok=True)
        link.unlink(missing_ok=True)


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

    Use as a context manager, or call :meth:`close` at the end: it waits for the last write and
    removes the kept previous version (module docstring).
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
        self._current: _Version | None = None  # the version this writer wrote last
        self._kept: tuple[Path, _Version] | None = None  # the version before it, kept beside the file
        self._outcome: tuple[_Version, tuple[Path, _Version] | None] | None = None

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
        kept = self._kept
        start = self._written
        if kept is not None and 0 < kept[1].updates < len(sim.history):
            start = kept[1].updates  # appended to the kept version in place
        update = ResultsUpdate.of(sim, start)
        self._pending = len(sim.history)
        if not self.background:
            self._commit(update)
            self._settle()
            return
        self._thread = threading.Thread(
            target=self._commit, args=(update,), name="hipwear-results-writer", daemon=True
        )
        self._thread.start()

    def _commit(self, update: ResultsUpdate) -> None:
        try:
            self._outcome = _commit(update, self.path, self._current, self._kept)
        except BaseException as exc:  # anything goes back to the caller's thread
            self._error = exc

    def _settle(self) -> None:
        """Take the outcome of the write just finished; raise its error."""
        error, self._error = self._error, None
        outcome, self._outcome = self._outcome, None
        if error is not None:
            self._current = self._kept = None  # a failed write drops the kept version
            if isinstance(error, ResultsFileError):
                raise error
            raise ResultsFileError(f"{self.path}: the results write failed: {error}") from error
        if outcome is not None:
            self._current, self._kept = outcome
        self._written = self._pending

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
        self._settle()

    def close(self) -> None:
        """Wait for the last write (see :meth:`wait`) and remove the kept previous version."""
        try:
            self.wait()
        finally:
            if self._thread is None and self._kept is not None:
                self._kept[0].unlink(missing_ok=True)
                self._kept = None

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
