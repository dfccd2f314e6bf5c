"""A long run's history maps kept in a temporary file, read back through memory maps.

A wear run keeps every update's :class:`~hipwear.simulation.Snapshot`, and each holds six maps:
the accumulated cup and head wear depths, the cycle's time-averaged pressure and film, and the
cycle's cup and head wear per cycle.  At 257 nodes that is 4.2 MB per update and 0.63 GB after
150 updates (session 33), a third of the run's resident memory at its end, though nothing reads
the maps of earlier updates while the run goes on (the results file appends the new update's
rows; a full write, the first one and where the restart state changed shape, reads them all).

:class:`MapSpill` writes such an array to an unlinked temporary file (``tempfile``'s directory,
``TMPDIR``) with an ordinary write, so its pages are the operating system's file cache, not the
process's memory, and returns a read-only :class:`numpy.memmap` of it: the same values, shape
and dtype, bit for bit.  Reading a map brings its pages into the process's resident set, and they
stay there (each update's results write reads the new update's maps: 2.6 MB per update at 257
nodes, 88 MB after 33 updates of session 37's fresh run); :meth:`MapSpill.release` hands them
back (``madvise(MADV_DONTNEED)`` on each map: for a file mapping the next read faults them in
again from the file cache, with the same values).  The file disappears with the last map of it
(also after a SIGKILL: it has no name).
:class:`hipwear.Simulation` keeps its snapshots' maps there above
:data:`hipwear.ehl.MEMORY_GRID_LIMIT` (129) nodes.
"""

from __future__ import annotations

import mmap
import tempfile
import weakref
from typing import Any

import numpy as np

from .grid import FloatArray

__all__ = ["MapSpill"]


class MapSpill:
    """Arrays kept in one unlinked temporary file, returned as read-only memory maps (module docstring).

    Parameters
    ----------
    directory : str, optional
        Where the file is made (default: ``tempfile.gettempdir()``).
    """

    def __init__(self, directory: str | None = None) -> None:
        self._file: Any = tempfile.TemporaryFile(dir=directory)
        self.nbytes = 0  # bytes written so far
        self._maps: list[weakref.ref[np.memmap]] = []  # what release() hands back

    def keep(self, array: Any) -> FloatArray:
        """Return a read-only memory map of a copy of ``array`` in the file (the same bits).

        An array that is already one of this file's maps is returned as it is.
        """
        if self.holds(array):
            return array
        values = np.ascontiguousarray(array)
        offset = self.nbytes
        self._file.seek(offset)
        self._file.write(values.tobytes())
        self._file.flush()
        self.nbytes += values.nbytes
        kept = np.memmap(self._file, dtype=values.dtype, mode="r", offset=offset, shape=values.shape)
        kept.setflags(write=False)
        kept._hipwear_spill = self  # type: ignore[attr-defined]
        self._maps.append(weakref.ref(kept))
        return kept

    def release(self) -> int:
        """Hand the pages read from the maps back to the file cache; return the maps released.

        The maps stay valid (a later read faults the pages in again).  Maps no longer referenced
        are forgotten.  Without ``madvise`` (not Linux) nothing is released.
        """
        advice = getattr(mmap, "MADV_DONTNEED", None)
        alive = [ref for ref in self._maps if ref() is not None]
        self._maps = alive
        if advice is None:
            return 0
        released = 0
        for ref in alive:
            kept = ref()
            region = getattr(kept, "_mmap", None)
            if region is not None:
                region.madvise(advice)
                released += 1
        return released

    def holds(self, array: Any) -> bool:
        """Whether ``array`` is one of this file's maps."""
        return isinstance(array, np.memmap) and getattr(array, "_hipwear_spill", None) is self
