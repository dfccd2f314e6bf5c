"""Film-dependent Archard wear of cup and head (model.md 7), and the head-fixed grid (model.md 2).

The wear law (model.md W1, Archard with the Sharif et al. 2006 film factor)::

    dd/dt = k_w p v (R_a / h_eff)^a ,   h_eff = max(h, h_0) ,   v = R |omega x r_hat|

is evaluated on the cup grid at each time step.  Over one cycle (model.md 7.2, W2-W3) the cup
increment accumulates on the cup grid, and the same increment at the same physical point goes to
the head point under it: head node ``r_hat_H`` sits at ``r_hat_C = Q(t) r_hat_H`` in the cup,
where the cup rate is sampled bilinearly.  Every DN cycles the geometry is updated with DN times
the cycle maps (W4, :class:`WearState`).  The film sees the head wear as ``d_h(Q^T r_hat)``
sampled on the periodic head grid (model.md 2, :func:`head_depth_on_cup`).

Arrays: cup fields ``(n, n)`` on :class:`hipwear.grid.CupGrid`, head fields ``(n, 2(n - 1))`` on
:class:`HeadGrid`; SI units (m, Pa, m/s, s).  The law's parameters are
:class:`hipwear.wear_params.WearLaw` (re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ._kernels.wear import (
    apply_cup_plan,
    apply_head_plan,
    sample_cup_field,
    sample_cup_support,
    sample_head_field,
)
from .errors import InvalidParameterError
from .grid import CupGrid, FloatArray, set_frozen, unit_vectors
from .reynolds import surface_velocity

if TYPE_CHECKING:
    from .wear_sampling import SamplingPlans
from .wear_params import WearLaw

__all__ = [
    "CycleWearAccumulator",
    "HeadGrid",
    "WearLaw",
    "WearState",
    "contact_mobility",
    "cup_field_on_head",
    "film_factor",
    "head_depth_on_cup",
    "sliding_speed",
    "wear_mobility",
    "wear_rate",
]


def _is_integer(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


@dataclass(frozen=True)
class HeadGrid:
    """Head-fixed spherical grid, periodic in phi_H (model.md 2).

    Same convention as the cup grid (polar axis z of the head frame H, which equals the cup frame
    at zero joint angles), same spacing ``pi/(n - 1)`` in both directions, the whole sphere.

    Parameters
    ----------
    n : int
        Nodes in theta_H (odd, >= 9, as :class:`hipwear.grid.CupGrid`); ``2(n - 1)`` nodes in phi_H.
    radius : float
        Head radius R (m).

    Attributes
    ----------
    theta : ndarray, shape (n,)
        theta_H nodes ``i pi/(n - 1)`` in [0, pi] (rad).
    phi : ndarray, shape (2(n - 1),)
        phi_H nodes ``j pi/(n - 1)`` in [0, 2 pi) (rad); node 2(n - 1) would be node 0.
    dtheta, dphi : float
        Spacings (rad), both ``pi/(n - 1)``.
    weights : ndarray, shape (n, 2(n - 1))
        Node areas on the unit sphere (sr), ``sin(theta_i) dtheta dphi``: trapezoid in theta (zero
        at the poles), uniform in phi (the periodic trapezoid); they sum to about 4 pi.
    r_hat : ndarray, shape (3, n, 2(n - 1))
        Unit vectors of the nodes, head-frame components.
    """

    n: int
    radius: float = 0.014
    theta: FloatArray = field(init=False, repr=False)
    phi: FloatArray = field(init=False, repr=False)
    dtheta: float = field(init=False)
    dphi: float = field(init=False)
    weights: FloatArray = field(init=False, repr=False)
    r_hat: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not _is_integer(self.n) or self.n < 9 or self.n % 2 == 0:
            raise InvalidParameterError(
                f"head grid n = {self.n!r} must be an odd integer >= 9 (nodes in theta_H), as the cup grid"
            )
        if not (self.radius > 0 and np.isfinite(self.radius)):
            raise InvalidParameterError(f"head grid radius = {self.radius!r} must be a positive number of m")
        n = int(self.n)
        step = np.pi / (n - 1)
        theta = np.arange(n) * step
        phi = np.arange(2 * (n - 1)) * step
        sin_theta = np.sin(theta)
        sin_theta[[0, -1]] = 0.0
        weights = np.outer(sin_theta, np.full(phi.size, step * step))
        set_frozen(
            self,
            theta=theta,
            phi=phi,
            dtheta=step,
            dphi=step,
            weights=weights,
            r_hat=unit_vectors(theta, phi),
        )

    @classmethod
    def matching(cls, cup_grid: CupGrid) -> HeadGrid:
        """Return the head grid with the cup grid's spacing and radius."""
        return cls(cup_grid.n, cup_grid.radius)

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(n, 2(n - 1))``."""
        return (self.n, 2 * (self.n - 1))

    @property
    def node_area(self) -> FloatArray:
        """Node areas on the sphere of radius R (m**2), shape ``(n, 2(n - 1))``."""
        return self.weights * self.radius**2


# ----------------------------------------------------------------------------- the law


def film_factor(film_m: npt.ArrayLike, law: WearLaw) -> FloatArray:
    """Return the film factor (R_a / max(h, h_0))^a of model.md W1 (Sharif et al. 2006).

    Parameters
    ----------
    film_m : array_like
        Film thickness h (m).
    law : WearLaw
        R_a, a, h_0.
    """
    h_eff = np.maximum(np.asarray(film_m, dtype=float), law.floor_thickness_m)
    return np.asarray((law.roughness_m / h_eff) ** float(law.power), dtype=float)


def sliding_speed(grid: CupGrid, omega: npt.ArrayLike) -> FloatArray:
    """Return the sliding speed v = |U| = R |omega x r_hat| at the cup nodes (m/s), model.md 3.1.

    Parameters
    ----------
    grid : CupGrid
        Cup grid (its radius R is used).
    omega : array_like, shape (3,)
        Head angular velocity relative to the cup, cup-frame components (rad/s).

    Returns
    -------
    ndarray, shape (n, n)
        ``R sqrt(U_theta^2 + U_phi^2)`` with the components (R2).
    """
    u_theta, u_phi = surface_velocity(grid.theta[:, None], grid.phi[None, :], np.asarray(omega, dtype=float))
    return np.asarray(grid.radius * np.hypot(u_theta, u_phi), dtype=float)


def wear_rate(
    pressure_pa: npt.ArrayLike, film_m: npt.ArrayLike, sliding_speed_m_s: npt.ArrayLike, law: WearLaw
) -> FloatArray:
    """Return the linear wear rate dd/dt = k_w p v (R_a / max(h, h_0))^a (m/s), model.md W1.

    Parameters
    ----------
    pressure_pa : array_like
        Pressure p >= 0 (Pa), boundary-film pressures included (model.md 7.2).
    film_m : array_like
        Film thickness h (m); the floor h_0 of ``law`` applies below it.
    sliding_speed_m_s : array_like
        Sliding speed v (m/s), :func:`sliding_speed`.
    law : WearLaw
        k_w, R_a, a, h_0.

    Returns
    -------
    ndarray
        The broadcast shape of the inputs, typically (n, n) on the cup grid.

    Raises
    ------
    InvalidParameterError
        A negative or non-finite pressure (the film cannot pull; a solver bug would otherwise
        appear as negative wear).
    """
    p = _checked_pressure(pressure_pa)
    return np.asarray(p * _contact_mobility(p, film_m, sliding_speed_m_s, law), dtype=float)


def contact_mobility(
    pressure_pa: npt.ArrayLike, film_m: npt.ArrayLike, sliding_speed_m_s: npt.ArrayLike, law: WearLaw
) -> FloatArray:
    """Return :func:`wear_mobility` where p > 0 and 0 elsewhere (m/(Pa s)), model.md W1.

    The wear rate is p times the mobility, so only the pressurised nodes need the film factor's
    power (the contact: a few hundred of the 4225 nodes at 65; 80 us per full 65-node map, 200
    maps per wear update).  Where p > 0 the values are :func:`wear_mobility`'s, the same
    operations on the same elements.

    Parameters
    ----------
    pressure_pa : array_like
        Pressure p >= 0 (Pa).
    film_m, sliding_speed_m_s, law
        As :func:`wear_mobility`.

    Returns
    -------
    ndarray
        The broadcast shape of the inputs.

    Raises
    ------
    InvalidParameterError
        A negative or non-finite pressure.
    """
    return _contact_mobility(_checked_pressure(pressure_pa), film_m, sliding_speed_m_s, law)


def _checked_pressure(pressure_pa: npt.ArrayLike) -> FloatArray:
    """Return the pressure as a float array; raise unless finite and >= 0 (Pa)."""
    p = np.asarray(pressure_pa, dtype=float)
    good = np.isfinite(p) & (p >= 0.0)
    if not good.all():
        bad = p[~good]
        raise InvalidParameterError(
            f"pressure must be finite and >= 0 Pa for the wear law; {bad.size} values are not "
            f"(first: {bad.flat[0]:g} Pa)"
        )
    return p


def _contact_mobility(
    p: FloatArray, film_m: npt.ArrayLike, sliding_speed_m_s: npt.ArrayLike, law: WearLaw
) -> FloatArray:
    """:func:`contact_mobility` of a checked pressure ``p``."""
    h = np.asarray(film_m, dtype=float)
    v = np.asarray(sliding_speed_m_s, dtype=float)
    shape = np.broadcast_shapes(p.shape, h.shape, v.shape)
    p_b, h_b, v_b = np.broadcast_to(p, shape), np.broadcast_to(h, shape), np.broadcast_to(v, shape)
    contact = p_b > 0.0
    out = np.zeros(shape)
    out[contact] = wear_mobility(h_b[contact], v_b[contact], law)
    return out


def wear_mobility(film_m: npt.ArrayLike, sliding_speed_m_s: npt.ArrayLike, law: WearLaw) -> FloatArray:
    """Return the wear rate per unit pressure k_w v (R_a / max(h, h_0))^a (m/(Pa s)), model.md W1.

    Parameters
    ----------
    film_m : array_like
        Film thickness h (m).
    sliding_speed_m_s : array_like
        Sliding speed v (m/s), :func:`sliding_speed`.
    law : WearLaw
        k_w, R_a, a, h_0.
    """
    v = np.asarray(sliding_speed_m_s, dtype=float)
    return np.asarray(law.coefficient_si * v * film_factor(film_m, law), dtype=float)


# ----------------------------------------------------------------------------- map transfer


def _rotation(q: npt.ArrayLike) -> FloatArray:
    m = np.ascontiguousarray(q, dtype=float)
    if m.shape != (3, 3):
        raise InvalidParameterError(f"rotation Q must have shape (3, 3), got {m.shape}")
    return m


def _check_shape(name: str, array: FloatArray, shape: tuple[int, int]) -> None:
    if array.shape != shape:
        raise InvalidParameterError(f"{name} must have shape {shape}, got {array.shape}")


def _checked_out(out: FloatArray, shape: tuple[int, int]) -> FloatArray:
    """Return ``out`` if the kernels can write it in place (they do not check bounds)."""
    _check_shape("out", out, shape)
    if out.dtype != np.float64 or not out.flags.c_contiguous or not out.flags.writeable:
        raise InvalidParameterError("out must be a writeable C-contiguous float64 array")
    return out


def cup_field_on_head(
    field_cup: npt.ArrayLike,
    q: npt.ArrayLike,
    cup_grid: CupGrid,
    head_grid: HeadGrid,
    out: FloatArray | None = None,
    plans: SamplingPlans | None = None,
) -> FloatArray:
    """Sample a cup-grid field at the head nodes, ``f(Q r_hat_H)``, 0 outside the cup (model.md 7.2).

    Parameters
    ----------
    field_cup : array_like, shape (n, n)
        Field on the cup grid (e.g. a wear rate, m/s).
    q : array_like, shape (3, 3)
        Head-to-cup rotation Q(t) (model.md 1.4), ``r_hat_C = Q r_hat_H``.
    cup_grid, head_grid : CupGrid, HeadGrid
        The two grids.
    out : ndarray, shape (n_h, 2(n_h - 1)), optional
        Output buffer, overwritten.
    plans : SamplingPlans, optional
        Kept sampling plans of these two grids (the same values, without the angles).

    Returns
    -------
    ndarray, shape ``head_grid.shape``
        Bilinear samples; head nodes with ``r_hat_C . n_cup < 0`` get 0.
    """
    f = np.ascontiguousarray(field_cup, dtype=float)
    _check_shape("cup field", f, cup_grid.shape)
    result = np.empty(head_grid.shape) if out is None else _checked_out(out, head_grid.shape)
    plan = None if plans is None else plans.cup_plan(q)
    if plan is not None:  # the same samples from the kept corners and weights
        apply_cup_plan(f, *plan, result)
        return result
    args = (f, cup_grid.inclination, cup_grid.dtheta, cup_grid.dphi, _rotation(q), head_grid.r_hat)
    support = _support_cone(f, cup_grid)
    if support is None:
        sample_cup_field(*args, 0.0, result)
    else:  # a wear rate is 0 outside the contact: most head nodes need no angles (same values)
        sample_cup_support(*args, *support, result)
    return result


def _support_cone(f: FloatArray, cup_grid: CupGrid) -> tuple[FloatArray, float] | None:
    """Return (axis, cos_limit) of :func:`hipwear._kernels.wear.sample_cup_support` for ``f``.

    The axis is the mean direction of the nodes where ``f`` is not 0, alpha the largest angle
    from it to one of them; the limit adds one cell diagonal (the farthest a bilinear corner lies
    from the sampled direction) and 1e-6 rad.  None where the nonzero nodes have no mean
    direction or the cone would cover the whole sphere (nothing could be skipped).
    """
    nonzero = np.flatnonzero(f)
    if nonzero.size == 0:
        return np.array([0.0, 0.0, 1.0]), 2.0  # every sample is 0
    dirs = cup_grid.r_hat.reshape(3, -1)[:, nonzero]
    axis = dirs.sum(axis=1)
    norm = float(np.linalg.norm(axis))
    if norm == 0.0:
        return None
    axis /= norm
    alpha = math.acos(min(1.0, float(np.min(axis @ dirs))))
    alpha += math.hypot(cup_grid.dtheta, cup_grid.dphi) + 1e-6
    return None if alpha >= math.pi else (axis, math.cos(alpha))


def head_depth_on_cup(
    head_depth: npt.ArrayLike,
    q: npt.ArrayLike,
    cup_grid: CupGrid,
    head_grid: HeadGrid,
    out: FloatArray | None = None,
    plans: SamplingPlans | None = None,
) -> FloatArray:
    """Return the head wear under each cup node, ``d_h(Q^T r_hat)`` (model.md 2), bilinear, periodic.

    Parameters
    ----------
    head_depth : array_like, shape (n_h, 2(n_h - 1))
        Head wear depth map d_h on the head grid (m).
    q : array_like, shape (3, 3)
        Head-to-cup rotation Q(t); the head point under cup node r_hat is ``Q^T r_hat``.
    cup_grid, head_grid : CupGrid, HeadGrid
        The two grids.
    out : ndarray, shape (n, n), optional
        Output buffer, overwritten.
    plans : SamplingPlans, optional
        Kept sampling plans of these two grids (the same values, without the angles).

    Returns
    -------
    ndarray, shape (n, n)
        d_h seen by the film at the cup nodes (m).
    """
    d = np.ascontiguousarray(head_depth, dtype=float)
    _check_shape("head depth", d, head_grid.shape)
    result = np.empty(cup_grid.shape) if out is None else _checked_out(out, cup_grid.shape)
    plan = None if plans is None else plans.head_plan(q)
    if plan is not None:
        apply_head_plan(d, *plan, result)
        return result
    q_t = np.ascontiguousarray(_rotation(q).T)
    sample_head_field(d, head_grid.dtheta, head_grid.dphi, q_t, cup_grid.r_hat, result)
    return result


# ----------------------------------------------------------------------------- accumulation


class CycleWearAccumulator:
    """Wear depth of cup and head accumulated over one cycle (model.md 7.2, W2-W3).

    Parameters
    ----------
    cup_grid : CupGrid
        Cup grid, where the rates are given.
    head_grid : HeadGrid
        Head grid, where the head's share is deposited.
    plans : SamplingPlans, optional
        Kept sampling plans of the two grids (:mod:`hipwear.wear_sampling`; the same maps).

    Attributes
    ----------
    cup_depth : ndarray, shape (n, n)
        Cup wear depth so far in this cycle (m).
    head_depth : ndarray, shape (n_h, 2(n_h - 1))
        Head wear depth so far in this cycle (m).
    steps : int
        Steps added.
    """

    def __init__(self, cup_grid: CupGrid, head_grid: HeadGrid, plans: SamplingPlans | None = None) -> None:
        self.cup_grid = cup_grid
        self.head_grid = head_grid
        self.plans = plans
        self.cup_depth = np.zeros(cup_grid.shape)
        self.head_depth = np.zeros(head_grid.shape)
        self.steps = 0
        self._cup_buffer = np.empty(cup_grid.shape)
        self._head_buffer = np.empty(head_grid.shape)

    def reset(self) -> None:
        """Zero the maps for a new cycle."""
        self.cup_depth[...] = 0.0
        self.head_depth[...] = 0.0
        self.steps = 0

    def add_step(self, rate_cup: npt.ArrayLike, q: npt.ArrayLike, dt: float) -> None:
        """Add one time step: ``Dd = rate Dt`` on the cup and at the head points under it (W2).

        Parameters
        ----------
        rate_cup : array_like, shape (n, n)
            Wear rate on the cup grid at this step (m/s), :func:`wear_rate`.
        q : array_like, shape (3, 3)
            Head-to-cup rotation Q(t_k) at this step.
        dt : float
            Time step Dt (s), > 0.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise InvalidParameterError(f"time step dt = {dt!r} s must be a positive finite number of s")
        rate = np.ascontiguousarray(rate_cup, dtype=float)
        _check_shape("cup wear rate", rate, self.cup_grid.shape)
        np.multiply(rate, dt, out=self._cup_buffer)
        self.cup_depth += self._cup_buffer
        cup_field_on_head(
            self._cup_buffer, q, self.cup_grid, self.head_grid, out=self._head_buffer, plans=self.plans
        )
        self.head_depth += self._head_buffer
        self.steps += 1

    def maps(self) -> tuple[FloatArray, FloatArray]:
        """Return copies of (cup_depth, head_depth) of the cycle (m)."""
        return self.cup_depth.copy(), self.head_depth.copy()

    def volumes(self) -> tuple[float, float]:
        """Return (V_cup, V_head) = sum d A over each grid (m^3), model.md 7.2."""
        return _volumes(self.cup_depth, self.head_depth, self.cup_grid, self.head_grid)


def _volumes(
    cup: FloatArray, head: FloatArray, cup_grid: CupGrid, head_grid: HeadGrid
) -> tuple[float, float]:
    """Return (V_cup, V_head) = sum d A (m^3)."""
    return float(np.sum(cup * cup_grid.node_area)), float(np.sum(head * head_grid.node_area))


@dataclass
class WearState:
    """Accumulated wear of both surfaces over the geometry updates (model.md 7.2, W4).

    Parameters
    ----------
    cup_grid : CupGrid
        Cup grid.
    head_grid : HeadGrid
        Head grid.
    cup_depth : ndarray, shape (n, n), optional
        Accumulated cup wear depth d_c (m); zeros by default.
    head_depth : ndarray, shape (n_h, 2(n_h - 1)), optional
        Accumulated head wear depth d_h (m); zeros by default.
    cycles : int
        Cycles accounted for so far, N.
    """

    cup_grid: CupGrid
    head_grid: HeadGrid
    cup_depth: FloatArray = field(default_factory=lambda: np.zeros(0))
    head_depth: FloatArray = field(default_factory=lambda: np.zeros(0))
    cycles: int = 0

    def __post_init__(self) -> None:
        for name, shape in (("cup_depth", self.cup_grid.shape), ("head_depth", self.head_grid.shape)):
            value = getattr(self, name)
            value = np.zeros(shape) if value.size == 0 else np.array(value, dtype=float)
            _check_shape(name, value, shape)
            setattr(self, name, value)

    def update(self, cycle_cup: npt.ArrayLike, cycle_head: npt.ArrayLike, interval: int) -> None:
        """Add ``interval`` times one cycle's wear: ``d += DN d^cycle`` on both grids (W4).

        Parameters
        ----------
        cycle_cup, cycle_head : array_like
            One cycle's wear maps (m), :meth:`CycleWearAccumulator.maps`.
        interval : int
            DN, cycles represented by this cycle (:attr:`WearLaw.update_interval`), >= 1.
        """
        if not _is_integer(interval) or interval < 1:
            raise InvalidParameterError(f"update interval = {interval!r}: must be an integer >= 1 cycles")
        cup = np.asarray(cycle_cup, dtype=float)
        head = np.asarray(cycle_head, dtype=float)
        _check_shape("cycle cup wear", cup, self.cup_grid.shape)
        _check_shape("cycle head wear", head, self.head_grid.shape)
        self.cup_depth += interval * cup
        self.head_depth += interval * head
        self.cycles += int(interval)

    def depth_on_cup(
        self, q: npt.ArrayLike, out: FloatArray | None = None, plans: SamplingPlans | None = None
    ) -> FloatArray:
        """Return the gap opening by wear at the cup nodes, ``d_c + d_h(Q^T r_hat)`` (m), model.md 2.

        ``plans``: kept sampling plans of the two grids (:mod:`hipwear.wear_sampling`).
        """
        result = head_depth_on_cup(self.head_depth, q, self.cup_grid, self.head_grid, out=out, plans=plans)
        result += self.cup_depth
        return result

    def max_depths(self) -> tuple[float, float]:
        """Return (max d_c, max d_h) (m)."""
        return float(self.cup_depth.max()), float(self.head_depth.max())

    def volumes(self) -> tuple[float, float]:
        """Return (V_cup, V_head) = sum d A (m^3), model.md 7.2."""
        return _volumes(self.cup_depth, self.head_depth, self.cup_grid, self.head_grid)
