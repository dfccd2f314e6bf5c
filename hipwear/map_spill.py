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
and dtype, bit for bit; reading it maps the pages in (a full results write reads them all).  The
file disappears with the last map of it (also after a SIGKILL: it has no name).
:class:`hipwear.Simulation` keeps its snapshots' maps there above
:data:`hipwear.ehl.MEMORY_GRID_LIMIT` (129) nodes.
"""

from __future__ import annotations

import tempfile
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
        return kept

    def holds(self, array: Any) -> bool:
        """Whether ``array`` is one of this file's maps."""
        return isinstance(array, np.memmap) and getattr(array, "_hipwear_spill", None) is self
