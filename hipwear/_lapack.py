"""LAPACK's LU solve called directly, without ``scipy.linalg.lu_solve``'s per-call wrapper.

``scipy.linalg.lu_solve`` (scipy 1.17) goes through a batching decorator, an array conversion,
shape checks and a LAPACK lookup before it calls ``?getrs``: about 15 us per call under
cProfile, against LU solves of small blocks (the dense window, the row-update capacitance
matrices) called about 80000 times in a 15 MC run at 65 nodes.  :func:`lu_solve` makes the same
``?getrs`` call (the same LAPACK routine for the same dtypes, so the same result to the bit).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import get_lapack_funcs

__all__ = ["lu_solve"]

_GETRS: dict[tuple[str, str], Any] = {}


def lu_solve(lu_and_piv: tuple[np.ndarray, np.ndarray], b: np.ndarray, trans: int = 0) -> np.ndarray:
    """Return x with A x = b (``trans`` 0) or A^T x = b (1), A = ``scipy.linalg.lu_factor``'s (lu, piv).

    ``b``: shape (n,) or (n, k), finite (not checked), not overwritten.  The result's dtype is
    the common type of ``lu`` and ``b``, as scipy's.

    Raises
    ------
    ValueError
        ``b``'s first dimension is not ``lu``'s order, or LAPACK reports an illegal argument.
    """
    lu, piv = lu_and_piv
    b = np.asarray(b)
    if b.shape[0] != lu.shape[0]:
        raise ValueError(f"shapes of lu {lu.shape} and b {b.shape} are incompatible")
    key = (lu.dtype.char, b.dtype.char)
    getrs = _GETRS.get(key)
    if getrs is None:
        getrs = _GETRS[key] = get_lapack_funcs(("getrs",), (lu, b))[0]
    if b.size == 0:
        return np.empty(b.shape, dtype=getrs.dtype)
    x, info = getrs(lu, piv, b, trans=trans, overwrite_b=False)
    if info != 0:
        raise ValueError(f"illegal value in argument {-info} of LAPACK {getrs.typecode}getrs")
    return x
