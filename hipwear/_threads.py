"""One BLAS thread unless the user chose otherwise; imported by :mod:`hipwear` before NumPy.

Measured on the 2-core machines: a warm 65-node gait cycle takes 3.67 s with one OpenBLAS thread
and 4.60 s with two, and up to 8x longer when two runs share the cores.  The thread count also
changes the last bits of the dense factorisations (~1e-13), so a resumed run must use the same
count as the run it continues.  Setting a variable beforehand (e.g. ``OPENBLAS_NUM_THREADS=2``)
overrides this.

The variables only act on a BLAS library loaded after them.  A script that imports NumPy before
hipwear (``import numpy as np`` first) has NumPy's OpenBLAS, and SciPy's if imported, already
running one thread per core; those are then set to one thread at run time (threadpoolctl), unless
the user set one of the variables.  Session 34 found such a script's 257-node wear updates
(resumed at 15.4 MC, three updates) ending 3.1e-9 relative off in volume from the same updates
run by ``hipwear run`` (one thread).
"""

from __future__ import annotations

import os
import sys

_NAMES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
USER_SET = any(name in os.environ for name in _NAMES)  # the user chose a thread count
BLAS_LOADED_BEFORE = "numpy" in sys.modules  # NumPy (and its BLAS) imported before hipwear

for _name in _NAMES:
    os.environ.setdefault(_name, "1")


def limit_loaded_blas() -> bool:
    """Set the BLAS libraries loaded so far to one thread (module docstring); whether it was done.

    Nothing is done where the user set a thread count or NumPy was imported after hipwear (then
    the variables above act), or where threadpoolctl (a dependency) is missing or finds no BLAS
    library to limit.
    """
    if USER_SET or not BLAS_LOADED_BEFORE:
        return False
    try:
        from threadpoolctl import threadpool_info, threadpool_limits
    except ImportError:  # a broken install: hipwear still imports, with the threads as they are
        return False

    if not any(info.get("user_api") == "blas" for info in threadpool_info()):
        return False
    threadpool_limits(limits=1, user_api="blas")
    return True


LIMITED_AT_IMPORT = limit_loaded_blas()
