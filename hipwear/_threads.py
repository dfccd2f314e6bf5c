"""One BLAS thread unless the user chose otherwise; imported by :mod:`hipwear` before NumPy.

Measured on the 2-core machines: a warm 65-node gait cycle takes 3.67 s with one OpenBLAS thread
and 4.60 s with two, and up to 8x longer when two runs share the cores.  The thread count also
changes the last bits of the dense factorisations (~1e-13), so a resumed run must use the same
count as the run it continues.  Setting a variable beforehand (e.g. ``OPENBLAS_NUM_THREADS=2``)
overrides this; it has no effect if NumPy was imported before hipwear.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
