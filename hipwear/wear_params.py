"""Parameters of the film-dependent Archard wear law (model.md 7.1-7.3, section 9).

Kept apart from :mod:`hipwear.params` so the wear model can grow its own parameters; same
pattern: user units stored (mm^3/(N m), nm, cycles), SI through read-only properties, a bad value
raises :class:`hipwear.errors.InvalidParameterError` naming the parameter, its range and unit.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import param

from .errors import InvalidParameterError
from .params import ParamsBase

__all__ = ["RunSettings", "WearLaw"]

# Parameters that must be strictly positive, with why (the generic range message reads "0 to ...").
_POSITIVE = {
    "coefficient": "a zero or negative wear coefficient gives no wear or negative wear",
    "roughness": "the film factor (R_a/h)^a needs a positive composite roughness",
}


class WearLaw(ParamsBase):
    """Parameters of the film-dependent Archard law (model.md 7.1, W1; defaults 7.3 and section 9).

    Values are stored in the units users quote (mm^3/(N m), nm, cycles); the ``*_si`` and ``*_m``
    properties give SI.  The default k_w = 1.3e-9 mm^3/(N m) = 1.3e-18 m^3/(N m) is the
    back-estimate of model.md 7.3, to be calibrated.
    """

    units: ClassVar[dict[str, str]] = {
        "coefficient": "mm^3/(N m)",
        "roughness": "nm",
        "power": "",
        "floor_thickness": "nm",
        "update_interval": "cycles",
        "max_deposit": "nm",
    }

    coefficient = param.Number(
        1.3e-9,
        bounds=(0.0, 1e-3),
        inclusive_bounds=(False, True),
        doc="Dimensional wear coefficient k_w (mm^3/(N m)), > 0; model.md 7.3 (to be calibrated).",
    )
    roughness = param.Number(
        40.0,
        bounds=(0.0, 1000.0),
        inclusive_bounds=(False, True),
        doc="Composite surface roughness R_a (nm), > 0.",
    )
    power = param.Number(2.24, bounds=(0.0, 5.0), doc="Power term a of the film factor (R_a/h)^a.")
    floor_thickness = param.Number(
        20.0, bounds=(0.1, 1000.0), doc="Boundary-film floor h_0 (nm): the law uses max(h, h_0)."
    )
    update_interval = param.Integer(
        100000, bounds=(1, 10_000_000), doc="Geometry-update interval DN (cycles), model.md 7.2."
    )
    max_deposit = param.Number(
        None,
        allow_None=True,
        bounds=(0.1, 10000.0),
        doc="Largest wear depth one geometry update may add on either surface (nm): an update "
        "whose DN cycles would deposit more covers only the cycles that deposit this much "
        "(step-size control of the explicit update, model.md W4).  None: every update covers DN.",
    )

    update_scheme: param.Selector[str] = param.Selector(
        default="implicit",
        objects=["explicit", "implicit"],
        doc="Geometry update: 'implicit' takes the elastic pressure response to the deposit into "
        "account (linearised backward Euler, hipwear.wear_update), stable for any DN and grid; "
        "'explicit' adds DN times the periodic cycle's wear (model.md W4, the paper's scheme).",
    )

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        if key in _POSITIVE and isinstance(value, (int, float, np.floating, np.integer)):
            if not isinstance(value, bool) and math.isfinite(value) and value <= 0:
                p = cls.param[key]
                unit = cls.units[key]
                raise InvalidParameterError(
                    f"{key} = {float(value):g} {unit} is not positive ({_POSITIVE[key]}); "
                    f"valid range > 0 to {p.bounds[1]:g} {unit}"
                )
        return super()._check_value(key, value)

    @property
    def coefficient_si(self) -> float:
        """k_w in m^3/(N m) = m^2/N (1 mm^3 = 1e-9 m^3)."""
        return float(self.coefficient) * 1e-9

    @property
    def roughness_m(self) -> float:
        """Composite roughness R_a (m)."""
        return float(self.roughness) * 1e-9

    @property
    def floor_thickness_m(self) -> float:
        """Boundary-film floor h_0 (m)."""
        return float(self.floor_thickness) * 1e-9

    def cycles_for_update(self, depth_rate_m: float, remaining: int) -> int:
        """Return the cycles the next update covers (>= 1).

        Parameters
        ----------
        depth_rate_m : float
            Largest wear depth per cycle on either surface (m/cycle) of the periodic cycle.
        remaining : int
            Cycles left in the run.
        """
        cycles = min(int(self.update_interval), int(remaining))
        if self.max_deposit is not None and depth_rate_m > 0.0:
            cycles = min(cycles, int(float(self.max_deposit) * 1e-9 / depth_rate_m))
        return max(1, cycles)


class RunSettings(ParamsBase):
    """How a wear simulation is run: length, gait, time steps (model.md 7.2, 8, 11 item 4).

    ``cycles`` is the total number of gait cycles N to simulate (the paper: 15 million); it must
    be at least the wear law's update interval (checked by :class:`hipwear.simulation.Simulation`,
    which sees both).
    """

    units: ClassVar[dict[str, str]] = {
        "cycles": "cycles",
        "steps": "steps per cycle",
        "max_cycles_per_update": "cycles",
        "periodic_tolerance": "",
        "preconditioner_lineage": "updates",
    }

    cycles = param.Integer(
        15_000_000, bounds=(1, 1_000_000_000), doc="Total gait cycles N to simulate (model.md 7.2: 1.5e7)."
    )
    gait = param.String("prosim", doc="Gait profile: a built-in name (prosim, iso14242) or a CSV path.")
    steps = param.Integer(100, bounds=(8, 2000), doc="Time steps per gait cycle (model.md 8: 100).")
    kinematics: param.Selector[str] = param.Selector(
        default="exact",
        objects=["exact", "fixed_axes"],
        doc="Angular velocity from the Cardan angles (model.md 1.4).",
    )
    max_cycles_per_update = param.Integer(
        8,
        bounds=(2, 100),
        doc="Gait cycles solved at most per geometry update while waiting for periodicity.",
    )
    periodic_tolerance = param.Number(
        0.01,
        bounds=(1e-6, 0.5),
        doc="Relative change of h_min(t) and of the per-cycle wear between consecutive cycles "
        "that counts as periodic (model.md 11 item 4: 1 %).",
    )
    split_cycle: param.Selector[str] = param.Selector(
        default="auto",
        objects=["auto", "on", "off"],
        doc="Solve the second half of each update's first pass from a predicted state beside the "
        "first half (hipwear.cycle_split; in a second process from 65 nodes on a machine with 2+ "
        "cores, the results the same either way); off: one sequential march; auto: on up to 257 "
        "nodes, off above (since session 37, when the history's maps went to a temporary file: "
        "257 nodes, three late updates resumed at 15 MC, the two processes 1.53 GB summed and "
        "26-32 % less time; 513 nodes not measured).",
    )
    preconditioner_lineage = param.Integer(
        8,
        bounds=(1, 1000),
        doc="Wear updates that may reuse the time steps' preconditioners stored by the first of "
        "them (each after an update solved in one cycle; 1: every update builds its own). "
        "A resumed run repeats the updates since the start of the last such lineage, so that it "
        "equals an uninterrupted one (hipwear.Simulation).",
    )
