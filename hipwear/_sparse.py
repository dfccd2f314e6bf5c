"""Compressed-row matrices from their parts, without scipy's index-array checks at every build.

The Newton linearisation and the Schur preconditioner build several CSR matrices per Newton
direction from arrays the compiled kernels write (int64 indices).  scipy stores such matrices with
int32 indices when they fit, and to decide that it scans the int64 arrays and copies them: 120-150
us per matrix of 30000 entries against 40-60 us from int32 arrays (measured, scipy 1.17; about 2400
matrices per wear update at 65 nodes).  :func:`csr` passes int32 arrays, so the matrices are the
same (values, indices and index dtype).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["csr"]

_INT32_MAX = np.iinfo(np.int32).max


def csr(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]) -> sp.csr_matrix:
    """Return the CSR matrix (data, indices, indptr) of ``shape``; ``data`` is not copied."""
    if max(shape) < _INT32_MAX and indices.size < _INT32_MAX:
        indices = indices.astype(np.int32, copy=False)
        indptr = indptr.astype(np.int32, copy=False)
    return sp.csr_matrix((data, indices, indptr), shape=shape, copy=False)
