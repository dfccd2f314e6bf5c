"""Comparison of two results datasets, shared by the resume tests (unit and SIGKILL)."""

from __future__ import annotations

import numpy as np
import xarray as xr

WALL_CLOCK = ("seconds",)  # differs between runs by nature


def assert_same_results(expected: xr.Dataset, actual: xr.Dataset, rtol: float = 1e-9) -> None:
    """Assert every data variable except wall-clock times agrees (floats to ``rtol``, others exactly).

    The issue's bound for a resumed run is a relative difference below 1e-9.
    """
    assert set(actual.data_vars) == set(expected.data_vars)
    for name in expected.data_vars:
        if name in WALL_CLOCK:
            continue
        x, y = np.asarray(expected[name].values), np.asarray(actual[name].values)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(y, x, rtol=rtol, atol=0.0, err_msg=name)
        else:
            assert np.array_equal(x, y), name
