"""Issue 4 acceptance 3 on a short horizon: the power-term study (model.md 7.1, 10.2).

The film factor (R_a/h_eff)^a drives the running-in: as the scar conforms, the film thickens and
the factor falls, the more steeply the larger a.  The issue asks for a = 1, 2 and 2.24 over
15 MC (Head 36 at 65 nodes in the README); this test runs 2 MC on the coarse 33-node grid with 10
steps per cycle (about 20 s per run) with the default implicit update.

Measured here (cup wear rate of the second MC as % of the first): a = 1: 80.1 %, a = 2: 66.2 %,
a = 2.24: 62.6 %; the per-update rates fall at every update for all three.
"""

from __future__ import annotations

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.report import wear_rates_per_mc
from hipwear.simulation import Simulation
from hipwear.wear_params import RunSettings, WearLaw

POWERS = (1.0, 2.0, 2.24)


def _rates(power: float) -> tuple[list[float], np.ndarray]:
    """Return the per-MC cup wear rates (mm^3/MC) and the per-update ones of a 2 MC Head 36 run."""
    params = get_preset("head36")
    params.numerics.grid = 33
    sim = Simulation(params, WearLaw(power=power), RunSettings(cycles=2_000_000, steps=10))
    history = sim.run()
    cycles = np.array([s.cycles for s in history], dtype=float)
    volume = np.array([s.volume_cup_m3 for s in history]) * 1e9
    return wear_rates_per_mc(cycles, volume), np.array([s.wear_rate_mm3_per_MC for s in history])


@pytest.mark.slow
def test_larger_power_gives_a_stronger_running_in() -> None:
    falls = []
    for power in POWERS:
        per_mc, per_update = _rates(power)
        assert len(per_mc) == 2
        assert np.all(np.diff(per_update) < 0.0), f"a = {power}: the wear rate must fall at every update"
        falls.append(per_mc[1] / per_mc[0])
    # the second MC's rate relative to the first: the larger a, the smaller
    assert falls[0] > falls[1] > falls[2], falls
    assert falls[2] < 0.9  # a substantial fall already in the second MC at the default a
