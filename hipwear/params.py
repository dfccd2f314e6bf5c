"""Parameter classes of hipwear (``param.Parameterized``, with bounds and units).

Values are stored in the units users think in (mm, um, GPa, deg, nm) and exposed in SI through
read-only properties (``*_m``, ``*_pa``, ``*_rad``).  Every class validates on construction,
through :meth:`ParamsBase.from_dict` and when a parameter of an existing instance is set (a
dashboard widget); a bad value raises :class:`InvalidParameterError` (a ``ValueError``) whose
message names the parameter, its valid range and its unit, and changes nothing.

Sources of the defaults: model.md section 9 (paper Table 1).
"""

from __future__ import annotations

import math
import numbers
from typing import Any, ClassVar, TypeVar

import param

from .errors import InvalidParameterError

__all__ = [
    "Geometry",
    "HipParams",
    "Lubricant",
    "Material",
    "Numerics",
    "OperatingPoint",
    "ParamsBase",
    "valid_grid_sizes",
]

T = TypeVar("T", bound="ParamsBase")


def valid_grid_sizes() -> tuple[int, ...]:
    """Return the allowed grid sizes (nodes per side), ``2**k + 1`` with ``4 <= k <= 10``."""
    return tuple(2**k + 1 for k in range(4, 11))


def _fmt(x: float) -> str:
    return f"{x:g}"


def _is_real(value: Any) -> bool:
    """Return whether ``value`` is a real number (NumPy scalars included, bools excluded)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_finite(value: float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the float range
        return False


class ParamsBase(param.Parameterized):
    """Common validation and dict round trip.

    Subclasses list the unit of each numeric parameter in ``units``.  The same checks run on
    construction, in :meth:`from_dict` and when a parameter is set on an existing instance
    (``params.geometry.head_diameter = 36.0``, as a dashboard widget does), so a bad value
    always raises :class:`InvalidParameterError` with the hipwear message and leaves the
    instance unchanged.
    """

    units: ClassVar[dict[str, str]] = {}

    def __init__(self, **params: Any) -> None:
        checked = {key: self._check_value(key, value) for key, value in params.items()}
        super().__init__(**checked)
        self._check_consistency(self._values())
        # From here on __setattr__ validates: param's own __init__ sets the values given above.
        self.__dict__["_hipwear_initialised"] = True

    def __setattr__(self, name: str, value: Any) -> None:
        """Validate a parameter set after construction (the constructor's checks and messages)."""
        if self.__dict__.get("_hipwear_initialised", False):
            cls = type(self)
            if name in cls.param and name != "name":
                value = self._check_value(name, value)
                self._check_consistency(self._values() | {name: value})
            elif not name.startswith("_") and not hasattr(cls, name):
                self._check_value(name, value)  # raises: unknown parameter, listing the valid ones
        super().__setattr__(name, value)

    def _values(self) -> dict[str, Any]:
        return {key: getattr(self, key) for key in self.param if key != "name"}

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        """Return ``value`` as stored, or raise :class:`InvalidParameterError`.

        An integral float for an integer parameter (``grid=129.0``) is stored as an ``int``;
        NumPy scalars are stored as Python numbers, so :meth:`to_dict` stays JSON-serialisable.
        """
        if key not in cls.param or key == "name":
            valid = ", ".join(k for k in cls.param if k != "name")
            raise InvalidParameterError(f"unknown parameter '{key}' for {cls.__name__}; valid: {valid}")
        p = cls.param[key]
        if isinstance(p, param.Boolean):
            if not isinstance(value, bool):
                raise InvalidParameterError(f"{key} must be true or false, got {value!r}")
            return value
        if isinstance(p, param.Selector):
            if value not in p.objects:
                choices = ", ".join(map(str, p.objects))
                raise InvalidParameterError(f"{key} must be one of {choices}, got {value!r}")
            return value
        if isinstance(p, param.Number):
            if value is None and p.allow_None:
                return None
            return cls._check_number(key, p, value)
        return value

    @classmethod
    def _check_number(cls, key: str, p: param.Number, value: Any) -> float | int:
        unit = cls.units.get(key, "")
        unit_s = f" {unit}" if unit else ""
        lo, hi = p.bounds if p.bounds is not None else (None, None)
        lo_s = _fmt(lo) if lo is not None else "-inf"
        hi_s = _fmt(hi) if hi is not None else "inf"
        rng = f"valid range {lo_s} to {hi_s}{unit_s}"
        if not _is_real(value):
            raise InvalidParameterError(f"{key} must be a number ({rng}), got {value!r}")
        if not _is_finite(value):
            raise InvalidParameterError(f"{key} must be a finite number ({rng}), got {value!r}")
        lo_ok = lo is None or (value > lo if p.inclusive_bounds[0] is False else value >= lo)
        hi_ok = hi is None or (value < hi if p.inclusive_bounds[1] is False else value <= hi)
        if not (lo_ok and hi_ok):
            raise InvalidParameterError(f"{key} = {_fmt(float(value))}{unit_s} is out of range: {rng}")
        if isinstance(p, param.Integer):
            if int(value) != value:
                raise InvalidParameterError(f"{key} must be an integer ({rng}), got {value!r}")
            return int(value)
        return value if isinstance(value, (int, float)) else float(value)

    @classmethod
    def _check_consistency(cls, values: dict[str, Any]) -> None:
        """Check relations between the parameter ``values`` (override in subclasses)."""

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter values as a plain (JSON-serialisable) dict."""
        return {
            key: value.to_dict() if isinstance(value, ParamsBase) else value
            for key, value in self._values().items()
        }

    @classmethod
    def from_dict(cls: type[T], data: dict[str, Any]) -> T:
        """Build and validate an instance from :meth:`to_dict` output (missing keys: defaults)."""
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            p = cls.param[key] if key in cls.param else None
            part = p.class_ if isinstance(p, param.ClassSelector) else None
            if isinstance(part, type) and issubclass(part, ParamsBase) and isinstance(value, dict):
                kwargs[key] = part.from_dict(value)
            else:
                kwargs[key] = value
        return cls(**kwargs)


class Geometry(ParamsBase):
    """Implant geometry: head, clearance, cup wall, support layer, cup inclination."""

    units: ClassVar[dict[str, str]] = {
        "head_diameter": "mm",
        "diametral_clearance": "um",
        "cup_wall_thickness": "mm",
        "support_thickness": "mm",
        "inclination": "deg",
    }

    head_diameter = param.Number(28.0, bounds=(10.0, 80.0), doc="Head diameter (mm).")
    diametral_clearance = param.Number(
        40.0,
        bounds=(1.0, 1000.0),
        doc="Diametral clearance 2(R_c - R_h) (um); must be positive: the cup is larger than the head.",
    )
    cup_wall_thickness = param.Number(9.5, bounds=(1.0, 30.0), doc="Metal cup wall thickness (mm).")
    support_thickness = param.Number(2.0, bounds=(0.0, 20.0), doc="Equivalent support layer thickness (mm).")
    inclination = param.Number(
        45.0, bounds=(0.0, 80.0), doc="Cup inclination beta from the vertical load line (deg)."
    )

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        if key == "diametral_clearance" and _is_real(value) and _is_finite(value) and value <= 0:
            raise InvalidParameterError(
                f"diametral_clearance = {_fmt(value)} um is not positive: the head would be as large "
                "as or larger than the cup; valid range 1 to 1000 um"
            )
        return super()._check_value(key, value)

    @classmethod
    def _check_consistency(cls, values: dict[str, Any]) -> None:
        clearance, diameter = values["diametral_clearance"], values["head_diameter"]
        if clearance * 1e-3 >= 0.1 * diameter:
            raise InvalidParameterError(
                f"diametral_clearance = {_fmt(clearance)} um is too large for a {_fmt(diameter)} mm head: "
                "the thin-film model needs clearance < 10 % of the diameter"
            )

    @property
    def head_radius_m(self) -> float:
        """Head radius R_h (m)."""
        return self.head_diameter * 0.5e-3

    @property
    def radial_clearance_m(self) -> float:
        """Radial clearance c = R_c - R_h (m)."""
        return self.diametral_clearance * 0.5e-6

    @property
    def cup_radius_m(self) -> float:
        """Cup bearing radius R_c (m)."""
        return self.head_radius_m + self.radial_clearance_m

    @property
    def cup_outer_radius_m(self) -> float:
        """Outer radius of the metal cup wall (m)."""
        return self.cup_radius_m + self.cup_wall_thickness * 1e-3

    @property
    def support_outer_radius_m(self) -> float:
        """Outer radius of the support layer, where the rigid backing starts (m)."""
        return self.cup_outer_radius_m + self.support_thickness * 1e-3

    @property
    def equivalent_radius_m(self) -> float:
        """Equivalent radius R' = R_h R_c / c of the ball on a plane (m), model.md 10.4."""
        return self.head_radius_m * self.cup_radius_m / self.radial_clearance_m

    @property
    def inclination_rad(self) -> float:
        """Cup inclination beta (rad)."""
        return math.radians(self.inclination)


class Material(ParamsBase):
    """Elastic constants of head, cup and the support layer behind the cup."""

    units: ClassVar[dict[str, str]] = {
        "head_modulus": "GPa",
        "cup_modulus": "GPa",
        "support_modulus": "GPa",
        "head_poisson": "",
        "cup_poisson": "",
        "support_poisson": "",
    }

    head_modulus = param.Number(210.0, bounds=(1.0, 1000.0), doc="Young's modulus of the head (GPa).")
    head_poisson = param.Number(0.3, bounds=(0.0, 0.49), doc="Poisson's ratio of the head.")
    cup_modulus = param.Number(210.0, bounds=(1.0, 1000.0), doc="Young's modulus of the cup (GPa).")
    cup_poisson = param.Number(0.3, bounds=(0.0, 0.49), doc="Poisson's ratio of the cup.")
    support_modulus = param.Number(
        2.27, bounds=(0.01, 1000.0), doc="Young's modulus of the equivalent support layer (GPa)."
    )
    support_poisson = param.Number(0.23, bounds=(0.0, 0.49), doc="Poisson's ratio of the support layer.")

    @property
    def equivalent_modulus_pa(self) -> float:
        """E' = 2 / [(1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2] (Pa), model.md 10.4."""
        return 2.0 / (
            (1 - self.head_poisson**2) / (self.head_modulus * 1e9)
            + (1 - self.cup_poisson**2) / (self.cup_modulus * 1e9)
        )


class Lubricant(ParamsBase):
    """Newtonian, incompressible, isoviscous lubricant (model.md section 9)."""

    units: ClassVar[dict[str, str]] = {"viscosity": "Pa s"}

    viscosity = param.Number(
        0.0009,
        bounds=(1e-5, 10.0),
        doc="Dynamic viscosity (Pa s); 0.0009 is the high-shear limit of synovial fluid.",
    )


class Numerics(ParamsBase):
    """Discretisation and solver settings."""

    units: ClassVar[dict[str, str]] = {
        "grid": "nodes per side",
        "tolerance": "",
        "load_tolerance": "",
        "floor_thickness": "nm",
        "max_iterations": "",
    }

    grid = param.Integer(
        129, bounds=(17, 1025), doc="Grid nodes per side in theta and phi, 2**k + 1 with k >= 4."
    )
    kernel: param.Selector[str] = param.Selector(
        default="layered",
        objects=["layered", "halfspace"],
        doc="Elastic kernel: layered cup + solid head (model.md 6.2) or Boussinesq half-space with E'.",
    )
    wedge_scheme: param.Selector[str] = param.Selector(
        default="first_order",
        objects=["first_order", "second_order_limited", "second_order"],
        doc=(
            "Upwinding of the wedge term (model.md 3.3): first order (the discretisation of the "
            "reference solutions, model.md 10.7), minmod-limited second order, or unlimited second order."
        ),
    )
    solver: param.Selector[str] = param.Selector(
        default="auto",
        objects=["auto", "newton", "multigrid"],
        doc=(
            "Steady solver: semismooth Newton-GMRES, or FAS multigrid V-cycles (hipwear.multigrid) "
            "down to 65 nodes, finished by Newton if the cycles stall (grids above 65 nodes; mostly "
            "floored contacts go to Newton). auto: multigrid from 257 nodes, Newton below (faster "
            "at 129). Time steps of the gait cycle always use Newton."
        ),
    )
    floor = param.Boolean(True, doc="Use the boundary-film floor h_0 (model.md section 2, paper Eq. 11).")
    floor_thickness = param.Number(20.0, bounds=(0.1, 1000.0), doc="Boundary-film floor h_0 (nm).")
    tolerance = param.Number(
        1e-8,
        bounds=(1e-14, 1e-2),
        doc="Relative Reynolds residual (to the cold-start residual) at convergence.",
    )
    load_tolerance = param.Number(
        1e-6, bounds=(1e-14, 1e-2), doc="Relative load error |F - F_p|/|F| at convergence."
    )
    max_iterations = param.Integer(200, bounds=(1, 100000), doc="Maximum nonlinear iterations per solve.")

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        value = super()._check_value(key, value)
        if key == "grid" and value not in valid_grid_sizes():
            raise InvalidParameterError(
                f"grid = {value!r} is not 2**k + 1 with 4 <= k <= 10; valid: "
                + ", ".join(map(str, valid_grid_sizes()))
            )
        return value

    @property
    def floor_thickness_m(self) -> float:
        """Boundary-film floor h_0 (m)."""
        return self.floor_thickness * 1e-9


class HipParams(ParamsBase):
    """Complete parameter set of one bearing: geometry, materials, lubricant, numerics."""

    geometry = param.ClassSelector(class_=Geometry, default=Geometry(), instantiate=True)
    material = param.ClassSelector(class_=Material, default=Material(), instantiate=True)
    lubricant = param.ClassSelector(class_=Lubricant, default=Lubricant(), instantiate=True)
    numerics = param.ClassSelector(class_=Numerics, default=Numerics(), instantiate=True)

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        p = cls.param[key] if key in cls.param and key != "name" else None
        if not isinstance(p, param.ClassSelector):
            return super()._check_value(key, value)
        expected = p.class_
        if not isinstance(value, expected):
            names = [c.__name__ for c in (expected if isinstance(expected, tuple) else (expected,))]
            raise InvalidParameterError(f"{key} must be a {' or '.join(names)}, got {type(value).__name__}")
        return value


class OperatingPoint(ParamsBase):
    """Steady operating point: a vertical load and a flexion-extension angular velocity.

    The load acts on the head along +y (superior, the simulator's load line) and the head
    rotates about the cup-frame x axis (model.md 1.1).
    """

    units: ClassVar[dict[str, str]] = {"load": "N", "omega": "rad/s"}

    load = param.Number(3000.0, bounds=(1.0, 20000.0), doc="Vertical (+y) load on the head (N).")
    omega = param.Number(
        2.0, bounds=(-50.0, 50.0), doc="Flexion-extension angular velocity about x (rad/s), non-zero."
    )

    @classmethod
    def _check_value(cls, key: str, value: Any) -> Any:
        value = super()._check_value(key, value)
        if key == "omega" and abs(value) < 1e-3:
            raise InvalidParameterError(
                f"omega = {_fmt(value)} rad/s: a steady film needs entrainment; |omega| must be at least "
                "0.001 rad/s (valid range -50 to 50 rad/s, non-zero)"
            )
        return value
