"""Golden regression: a small wear run must keep giving the recorded results.

Head 28, 33 nodes, 10 steps per cycle, 2 updates of 1e5 cycles (about 10 s).  The recorded
values (``data/wear_h28_g33.json``) are this code's own output when the file was written, not a
reference solution: the test catches unintended changes anywhere in the chain (kernels, Reynolds,
Newton, transient, wear, maps).  Tolerance 1e-4 relative: the per-step Newton tolerance (1e-6 in
the residual) lets harmless solver changes move the results by ~1e-6; physics changes move them
by far more.  After an intended change, regenerate with ``HIPWEAR_UPDATE_GOLDEN=1 pytest
tests/regression`` and say why in the commit.  (Until session 20 the implicit update counted
rounding-level pressures at a cavitation front as contact, and rounding changes in the solver
moved the first update's volume by up to 1e-4; with ``hipwear.wear_update.CONTACT_PRESSURE``
the session-19 and session-20 solvers give the same volumes to 12 digits.)
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.simulation import Simulation
from hipwear.wear_params import RunSettings, WearLaw

GOLDEN = Path(__file__).parent / "data" / "wear_h28_g33.json"


def _observed() -> dict[str, list[float]]:
    params = get_preset("head28")
    params.numerics.grid = 33
    sim = Simulation(params, WearLaw(update_interval=100_000), RunSettings(cycles=200_000, steps=10))
    history = sim.run()
    return {
        "volume_cup_mm3": [s.volume_cup_m3 * 1e9 for s in history],
        "volume_head_mm3": [s.volume_head_m3 * 1e9 for s in history],
        "max_depth_cup_um": [s.max_depth_cup_m * 1e6 for s in history],
        "max_depth_head_um": [s.max_depth_head_m * 1e6 for s in history],
        "h_central_nm_last_cycle": (history[-1].cycle.h_central_m * 1e9).tolist(),
        "p_max_MPa_last_cycle": (history[-1].cycle.p_max_pa * 1e-6).tolist(),
        "cycles_solved": [float(s.cycles_solved) for s in history],
    }


def test_small_wear_run_matches_the_recorded_results() -> None:
    observed = _observed()
    if os.environ.get("HIPWEAR_UPDATE_GOLDEN") == "1":
        GOLDEN.write_text(json.dumps(observed, indent=1) + "\n", encoding="utf-8")
        pytest.skip(f"golden file rewritten: {GOLDEN}")
    expected = json.loads(GOLDEN.read_text(encoding="utf-8"))
    assert observed.keys() == expected.keys()
    for key, values in expected.items():
        np.testing.assert_allclose(observed[key], values, rtol=1e-4, atol=0.0, err_msg=key)
