"""The steady (or one-time-step) EHL problem of the ball-in-socket joint, and its solution in SI.

:class:`SteadyProblem` assembles what every solver of :mod:`hipwear.ehl` needs once per grid and
operating point: the cup grid, the elastic kernel, the scales of model.md section 5 and the
Reynolds operator (model.md 3.3).  The unknowns are the dimensionless pressure P at the interior
nodes and the eccentricity X = e/c; node by node they satisfy one semismooth complementarity
system (model.md 3.2 and 2)::

    min( P,  (H - H0) / D00,  -sigma r ) = 0          (the floor term only when the floor is on)

where r is the Reynolds residual, H = 1 - X.r_hat + Dl the film (section 2) and Dl the ESDC
deformation (section 6).  A node is *cavitated* (P = 0, r <= 0), *fluid* (r = 0) or a
*boundary-film* node (H = H0, r <= 0): :func:`node_kinds`.  :class:`SteadyResult` is a converged
solution in SI units.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ._kernels import reynolds as reynolds_kernels
from .errors import InvalidParameterError
from .grid import CupGrid, FloatArray
from .params import HipParams, Numerics
from .reference import hamrock_dowson, hertz_ball_in_socket
from .reynolds import ReynoldsOperator

if TYPE_CHECKING:
    from .preconditioners import SolveMemory

__all__ = [
    "CAVITATED",
    "FLOOR",
    "FLUID",
    "HERTZ_CACHE_GRID_LIMIT",
    "SteadyProblem",
    "SteadyResult",
    "hamrock_dowson_central",
    "hertz_start",
    "hertz_start_deformed",
    "node_kinds",
    "row_scaling",
]

FLUID, CAVITATED, FLOOR = 0, 1, 2

# hertz_start_deformed keeps its pressure and deformation per load on grids up to this (0.27 MB
# per load at 129 nodes, 2 arrays; a gait cycle has 100 loads) ...
HERTZ_CACHE_GRID_LIMIT = 129
_HERTZ_CACHE_SIZE = 256  # ... and for at most this many loads (the least recently used dropped)


@dataclass(frozen=True)
class SteadyResult:
    """Converged steady EHL solution in SI units.

    Attributes
    ----------
    pressure, film : ndarray, shape (n, n)
        p (Pa) and h (m) on the cup grid.
    deformation : ndarray, shape (n, n), or None
        delta (m) on the cup grid; None on the time steps a gait cycle keeps
        (:class:`hipwear.transient.CycleSolver`: nothing reads them, and at 257 nodes they held
        53 MB per cycle; ``problem.deformation(pressure / problem.p_scale) * problem.clearance``
        gives it again).
    h_min_m, h_central_m : float
        Minimum film over the domain and film at the node nearest the load direction (m),
        model.md 10.1.
    p_max_pa : float
        Peak pressure (Pa).
    eccentricity_m : ndarray, shape (3,)
        Head-centre position e relative to the cup centre (m).
    load_error : float
        |F - F_p| / |F|.
    floor_fraction : float
        Fraction of the load carried by boundary-film (floor) nodes.
    residual_reduction : float
        Final scaled residual over that of the cold (Hertzian) start at full speed.
    history : tuple of float
        Scaled residual (merit) after each Newton iteration of the final solve, over its start.
    iterations, work_units : int
        Newton iterations; work units = fine-grid operator applications (residuals plus
        Jacobian-vector products, each one FFT deformation).
    multigrid_cycles : int
        FAS V-cycles on the final grid (``Numerics.solver = "multigrid"``; 0 with Newton).
    seconds : float
        Solve time (kernel construction and compilation excluded).
    """

    grid: CupGrid = field(repr=False)
    pressure: FloatArray = field(repr=False)
    film: FloatArray = field(repr=False)
    deformation: FloatArray | None = field(repr=False)
    h_min_m: float
    h_central_m: float
    p_max_pa: float
    eccentricity_m: FloatArray
    load_error: float
    floor_fraction: float
    residual_reduction: float
    iterations: int
    work_units: int
    seconds: float
    converged: bool
    kernel: str
    n_floor_nodes: int
    history: tuple[float, ...] = ()
    multigrid_cycles: int = 0

    def to_json_dict(self) -> dict[str, Any]:
        """Return the CLI's JSON record (keys are part of the contract, issue 2)."""
        return {
            "h_min_nm": self.h_min_m * 1e9,
            "h_central_nm": self.h_central_m * 1e9,
            "p_max_MPa": self.p_max_pa * 1e-6,
            "eccentricity_um": [float(x) * 1e6 for x in self.eccentricity_m],
            "load_error": self.load_error,
            "grid": self.grid.n,
            "work_units": self.work_units,
            "seconds": self.seconds,
            "iterations": self.iterations,
            "multigrid_cycles": self.multigrid_cycles,
            "converged": self.converged,
            "floor_fraction": self.floor_fraction,
            "n_floor_nodes": self.n_floor_nodes,
            "residual_reduction": self.residual_reduction,
            "kernel": self.kernel,
        }


class SteadyProblem:
    """Assembled steady problem: grid, kernel, scales, operator.  Build once, solve many.

    Parameters
    ----------
    params : HipParams
        Geometry, materials, lubricant, numerics.
    load : array_like, shape (3,)
        Force on the head F (N), cup frame (model.md section 0).
    omega : array_like, shape (3,)
        Head angular velocity (rad/s), cup frame.
    kernel : object, optional
        Prebuilt elastic kernel with ``influence`` (2n-1, 2n-1) in m/Pa and ``deformation(p)``;
        built from ``params`` when omitted.
    grid_nodes : int, optional
        Override of ``params.numerics.grid`` by any odd size (verification at 97 nodes, model.md 10.7).
    time_step : float, optional
        Time step Dt (s) of a transient step (backward-Euler squeeze term, model.md 3.3); then
        ``film_old`` (dimensionless H of the previous step, same grid) must be set before solving.
        None: steady.
    wedge_scheme : str, optional
        Override of ``params.numerics.wedge_scheme`` (the multigrid's coarse grids: first order).

    Notes
    -----
    :meth:`set_operating_point` moves a built problem to the next time step without rebuilding
    the kernel (the transient driver's use).  With ``memory`` (a :class:`SolveMemory`) and
    ``memory_key`` set, a solve reuses and stores its preconditioner and reference merit under
    that key (the driver sets the step index; None: no reuse).
    """

    def __init__(
        self,
        params: HipParams,
        load: FloatArray,
        omega: FloatArray,
        kernel: Any = None,
        grid_nodes: int | None = None,
        time_step: float | None = None,
        wedge_scheme: str | None = None,
    ) -> None:
        geo, num = params.geometry, params.numerics
        self.params = params
        if wedge_scheme is not None and wedge_scheme not in Numerics.param.wedge_scheme.objects:
            raise InvalidParameterError(
                f"wedge_scheme must be one of {', '.join(Numerics.param.wedge_scheme.objects)}, "
                f"got {wedge_scheme!r}"
            )
        self.wedge_scheme = num.wedge_scheme if wedge_scheme is None else wedge_scheme
        self.radius = geo.head_radius_m
        self.clearance = geo.radial_clearance_m
        self.viscosity = params.lubricant.viscosity
        self.grid = CupGrid(num.grid if grid_nodes is None else grid_nodes, geo.inclination_rad, self.radius)
        if kernel is None:
            from .elasticity import ElasticKernel

            kernel = ElasticKernel.build(self.grid, geo, params.material, num.kernel)
        self.kernel = kernel
        self.kernel_name = num.kernel
        # scales of model.md section 5 (omega_0 = 1 rad/s)
        self.p_scale = self.viscosity * self.radius**2 / self.clearance**2
        self.w_scale = self.p_scale * self.radius**2
        self.d_scale = self.p_scale / self.clearance
        self.influence = np.asarray(kernel.influence) * self.d_scale
        n = self.grid.n
        self.d00 = float(self.influence[n - 1, n - 1])
        self.floor = num.floor
        self.h0 = num.floor_thickness_m / self.clearance
        self.film_old: FloatArray | None = None
        self.set_operating_point(load, omega, time_step)
        self.interior = np.array(
            [i * n + j for i in range(1, n - 1) for j in range(1, n - 1)], dtype=np.int64
        )
        self.rigid_shape = np.ascontiguousarray(self.grid.r_hat.reshape(3, -1).T)  # (n*n, 3)
        self.load_rows = self.grid.weights.ravel()[None, :] * self.grid.r_hat.reshape(3, -1)  # (3, n*n)
        # its interior columns (the Newton system's load rows before scaling; 0.06-0.12 ms to
        # gather at 65 nodes, once per Newton direction).  Kept in the gather's own column-major
        # layout: the products with it (BLAS) round differently in row-major order.
        self.interior_load_rows = self.load_rows[:, self.interior]
        self.interior_load_rows.setflags(write=False)
        self.extra_film: FloatArray = np.zeros(self.grid.shape)
        # FAS right-hand side of the Reynolds rows (the multigrid's coarse problems; None: 0)
        self.reynolds_rhs: FloatArray | None = None
        self.memory: SolveMemory | None = None
        self.memory_key: Any = None
        # Hertzian start pressure and its deformation per load vector (hertz_start_deformed)
        self.hertz_cache: OrderedDict[bytes, tuple[FloatArray, FloatArray]] = OrderedDict()

    def set_operating_point(
        self, load: FloatArray, omega: FloatArray, time_step: float | None = None
    ) -> None:
        """Set the load F (N), angular velocity (rad/s) and time step (s, None: steady)."""
        load = np.asarray(load, dtype=float).reshape(3)
        omega = np.asarray(omega, dtype=float).reshape(3)
        if not np.all(np.isfinite(load)) or np.linalg.norm(load) <= 0:
            raise InvalidParameterError("load must be a finite, non-zero force vector in N")
        if not np.all(np.isfinite(omega)):
            raise InvalidParameterError("omega must be a finite angular velocity vector in rad/s")
        if time_step is not None and not (np.isfinite(time_step) and time_step > 0):
            raise InvalidParameterError(f"time_step must be a positive number of seconds, got {time_step!r}")
        self.load = load
        self.omega = omega
        self.w_target = load / self.w_scale
        # dimensionless time T = omega_0 t with omega_0 = 1 rad/s (model.md section 5)
        self.operator = ReynoldsOperator(
            self.grid,
            omega,
            time_step,
            second_order=self.wedge_scheme != "first_order",
            limiter=self.wedge_scheme == "second_order_limited",
        )

    # -- model evaluation -------------------------------------------------------------
    def deformation(self, pressure: FloatArray) -> FloatArray:
        """Return the dimensionless deformation Dl of a dimensionless pressure field."""
        return np.asarray(self.kernel.deformation(pressure)) * self.d_scale

    def rigid_film(self, ecc: FloatArray) -> FloatArray:
        """Return the rigid gap 1 - X.r_hat of the eccentric spheres (dimensionless), model.md section 2."""
        # np.tensordot(ecc, r_hat, axes=1)'s own product (the same dot of the same shapes, so the
        # same bits) without its axis bookkeeping: 6 against 24 us at 65 nodes, 2-3 per time step
        r_hat = self.grid.r_hat
        return 1.0 - np.dot(np.asarray(ecc).reshape(1, 3), r_hat.reshape(3, -1)).reshape(r_hat.shape[1:])

    def film(
        self, pressure: FloatArray, ecc: FloatArray, deformation: FloatArray | None = None
    ) -> FloatArray:
        """Return H = 1 - X.r_hat + Dl (+ wear/extra film), model.md section 2.

        ``deformation``: Dl of ``pressure`` when the caller has it already (saves one FFT).
        """
        if deformation is None:
            deformation = self.deformation(pressure)
        return self.rigid_film(ecc) + deformation + self.extra_film

    def load_of(self, pressure: FloatArray) -> FloatArray:
        """Return the dimensionless fluid force W_p = sum P w r_hat (model.md Eq. L1)."""
        return self.load_rows @ pressure.ravel()


def hertz_start(prob: SteadyProblem, film_target: float) -> tuple[FloatArray, FloatArray]:
    """Return a Hertzian pressure (R', E', model.md 10.4) and an eccentricity giving min H = film_target."""
    pressure, ecc, _ = hertz_start_deformed(prob, film_target)
    return pressure, ecc


def hertz_start_deformed(
    prob: SteadyProblem, film_target: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return :func:`hertz_start`'s (pressure, eccentricity) and the pressure's deformation Dl.

    ``prob.film(pressure, ecc, Dl)`` is then ``prob.film(pressure, ecc)`` without a second FFT.
    The pressure and Dl depend on the load alone (not on the wear gap or the film target): on
    grids up to ``HERTZ_CACHE_GRID_LIMIT`` nodes they are kept per load vector
    (``prob.hertz_cache``, read-only arrays), so the reference merit of a gait cycle's step
    (:meth:`hipwear.newton.NewtonSolver.reference_merit`, computed anew after every wear update)
    costs no FFT after the first update; the same bits as computing them again.
    """
    u_f = prob.load / float(np.linalg.norm(prob.load))
    cos_g = np.tensordot(u_f, prob.grid.r_hat, axes=1)
    key = prob.load.tobytes()
    cached = prob.hertz_cache.get(key)
    if cached is None:
        gamma_a = min(_hertz(prob)["half_angle_rad"], 1.2)
        gamma = np.arccos(np.clip(cos_g, -1.0, 1.0))
        p = np.where(gamma < gamma_a, np.sqrt(np.clip(1.0 - (gamma / gamma_a) ** 2, 0.0, None)), 0.0)
        p[[0, -1], :] = 0.0
        p[:, [0, -1]] = 0.0
        w = prob.load_of(p)
        pressure = p * float(np.dot(prob.w_target, u_f) / np.dot(w, u_f))
        deformation = prob.deformation(pressure)
        if prob.grid.n <= HERTZ_CACHE_GRID_LIMIT:
            for arr in (pressure, deformation):
                arr.setflags(write=False)
            prob.hertz_cache[key] = (pressure, deformation)
            while len(prob.hertz_cache) > _HERTZ_CACHE_SIZE:
                prob.hertz_cache.popitem(last=False)
    else:
        prob.hertz_cache.move_to_end(key)
        pressure, deformation = cached
    dl = deformation + prob.extra_film
    mask = cos_g > 0.2
    s = float(np.min((1.0 + dl[mask] - film_target) / cos_g[mask]))
    return pressure, s * u_f, deformation


def _hertz(prob: SteadyProblem) -> dict[str, float]:
    """Return the Hertz contact of the equivalent ball on a plane for ``prob`` (model.md 6.5)."""
    geo = prob.params.geometry
    return hertz_ball_in_socket(
        geo.head_radius_m,
        geo.cup_radius_m,
        prob.params.material.equivalent_modulus_pa,
        float(np.linalg.norm(prob.load)),
    )


def hamrock_dowson_central(prob: SteadyProblem) -> float:
    """Return the Hamrock-Dowson isoviscous-elastic central film estimate (m), model.md 10.4.

    The entrainment speed is floored at 1 um/s so a start without rotation (pure squeeze) still
    gets a finite target film.
    """
    geo = prob.params.geometry
    omega = max(float(np.linalg.norm(prob.omega)), 2e-6 / geo.head_radius_m)
    return hamrock_dowson(
        geo.head_radius_m,
        geo.cup_radius_m,
        prob.params.material.equivalent_modulus_pa,
        prob.viscosity,
        omega,
        float(np.linalg.norm(prob.load)),
    )["h_central_m"]


def node_kinds(
    prob: SteadyProblem, pressure: FloatArray, film: FloatArray, residual: FloatArray, sigma: FloatArray
) -> tuple[np.ndarray, FloatArray]:
    """Return the kind (FLUID, CAVITATED, FLOOR) and complementarity value of each interior node.

    phi = min(P, -sigma r, (H - h0)/D00) (the last only with the floor), model.md 3.2 and 2;
    the kind is the argmin.  ``residual`` is r (minus any FAS right-hand side), ``sigma`` the row
    scaling (:func:`row_scaling`); both full-grid fields but ``sigma`` (interior nodes).  The
    Newton merit and the multigrid's FAS defect use this one rule.
    """
    interior = prob.interior
    kind = np.empty(interior.size, dtype=np.int64)
    phi = np.empty(interior.size)
    reynolds_kernels.complementarity(
        np.ascontiguousarray(pressure).ravel(),
        np.ascontiguousarray(residual).ravel(),
        np.ascontiguousarray(film).ravel(),
        np.ascontiguousarray(sigma, dtype=float),
        interior,
        float(prob.h0),
        float(prob.d00),
        bool(prob.floor),
        kind,
        phi,
    )
    return kind, phi


def row_scaling(prob: SteadyProblem, pressure: FloatArray, film: FloatArray) -> FloatArray:
    """Return sigma = 1/|dr_ii/dP_ii| including the elastic self-term (model.md 3.3, semi-system)."""
    diag = prob.operator.jacobian_diagonal(pressure, film, prob.interior, prob.d00)
    return 1.0 / np.maximum(np.abs(diag), 1e-300)
