"""Linearly implicit geometry update: the elastic pressure response of the worn contact (model.md W4).

The explicit update of model.md W4 adds ``DN d^cycle``, the wear of the periodic cycle at the
geometry of N, for all DN cycles.  In a conforming contact the pressure answers a local gap
change ``Delta`` within the contact with ``C dp = s - Delta`` (C: the elastic compliance of
:mod:`hipwear.elasticity`, s: a rigid approach), so a spot that wears faster unloads.  Per unit
pressure a node wears ``g = sum_k k_w v_k (R_a/h_eff,k)^a Dt`` per cycle (the mobility summed
over the steps it carries pressure), so the explicit update of a perturbation of the wear map
with compliance eigenvalue lambda is multiplied by ``1 - DN g / lambda`` per update: it is
unstable for ``DN g / lambda > 2``.  lambda scales with the grid spacing (a one-cell spot has
lambda ~ D_00), so the stable DN halves with every grid refinement: the pit of the README's
257-node and 3 k_w runs.

This module takes that response implicitly (linearised backward Euler in the wear depth): the
pressure change dp over the update solves, on the nodes S that carry pressure in the cycle,

    (C_SS + DN G) dp = s - DN w ,   sum_S A dp r_hat = 0 (the load is unchanged) ,

with G = diag(g), w the explicit cup wear per cycle and s = e . r_hat a rigid shift (three
unknowns e, for the three force components).  Each step's rate becomes
``k_w v (R_a/h_eff)^a max(p_k + dp, 0)`` where ``p_k > 0`` (0 elsewhere), and the cup and head maps
are accumulated from those rates exactly as the explicit ones (:class:`CycleWearAccumulator`), so
the two volumes stay equal.  The correction is O(DN^2) for smooth wear (the same order as the
update's own error) and damps a one-cell mode by ``lambda / (lambda + DN g)`` instead of
amplifying it.

Simplifications (documented, not hidden): one dp for all steps (the stance contact spot moves
little in the cup frame); the film factor is held at its explicit value (the film in a
conforming contact changes little with a local gap change); the head's own gap change is not in
the linear system (its scar is swept, its rate per point lower), only its rates are corrected.

The linear system is symmetric positive definite (C is, G >= 0) and is solved by conjugate
gradients, C applied by the kernel's zero-padded FFT, preconditioned by T. Chan's optimal
circulant of the compliance over a box of the grid where C dominates the diagonal, and by
Jacobi where DN G does (:func:`_circulant_preconditioner`).

"Carries pressure" means p_k above ``CONTACT_PRESSURE`` (1e-9) times the step's p_max.  Both g
(the whole mobility of a step whose p_k > 0) and the corrected rate (``m max(p_k + dp, 0)`` where
p_k > 0) jump where p_k leaves 0, and the Newton solution leaves rounding-level pressures (about
1e-11 of p_max) at some fluid nodes of a cavitation front, which a change of rounding elsewhere
turns to 0 or back.  With ``p_k > 0`` as the test, such a change (session 20: four such nodes, the
inputs otherwise equal to 2e-11) moved dp by 0.3 % and the update's volume ratio by 7e-5 (33
nodes, 10 steps, the golden regression run); with the threshold the two inputs give the same
ratio to 2e-12 (thresholds of 1e-12 and 1e-9 the same ratio, 1e-6 another by 6e-6).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.fft

from ._parallel import run_pair
from .elasticity import ElasticKernel
from .errors import ConvergenceError, InvalidParameterError
from .grid import CupGrid, FloatArray
from .wear import CycleWearAccumulator, HeadGrid
from .wear_sampling import SamplingPlans

__all__ = ["CONTACT_PRESSURE", "ImplicitCorrection", "implicit_cycle_wear"]

CG_TOLERANCE = 1e-8  # relative residual of each conjugate-gradient solve
CONTACT_PRESSURE = 1e-9  # a node carries pressure at a step above this share of the step's p_max
CG_MAX_ITERATIONS = 500


@dataclass(frozen=True)
class ImplicitCorrection:
    """What the implicit update changed (diagnostics), SI units.

    Attributes
    ----------
    pressure_change : ndarray, shape (n, n)
        dp (Pa) on the cup grid, 0 outside the nodes that carry pressure.
    nodes : int
        Nodes in S.
    iterations : int
        Conjugate-gradient iterations of the four solves together.
    volume_ratio : float
        Cup volume per cycle after the correction over before.
    """

    pressure_change: FloatArray
    nodes: int
    iterations: int
    volume_ratio: float


def _pcg(
    apply: Callable[[FloatArray], FloatArray],
    rhs: FloatArray,
    precondition: Callable[[FloatArray], FloatArray],
) -> tuple[FloatArray, int]:
    """Solve ``apply(x) = rhs`` (SPD) by preconditioned conjugate gradients from x = 0.

    Stops where the (recursively updated) residual is at most ``CG_TOLERANCE`` times ``|rhs|``,
    as scipy's ``cg`` with ``rtol``; returns the solution and the iterations taken.
    """
    x = np.zeros_like(rhs)
    rhs_norm = float(np.linalg.norm(rhs))
    if rhs_norm == 0.0:
        return x, 0
    r = rhs.copy()
    z = precondition(r)
    p = z.copy()
    rz = float(r @ z)
    for iteration in range(1, CG_MAX_ITERATIONS + 1):
        q = apply(p)
        curvature = float(p @ q)
        if not (curvature > 0.0 and math.isfinite(curvature)):
            break  # not positive definite along p, or non-finite: reported below
        alpha = rz / curvature
        x += alpha * p
        r -= alpha * q
        if float(np.linalg.norm(r)) <= CG_TOLERANCE * rhs_norm:
            return x, iteration
        z = precondition(r)
        rz_next = float(r @ z)
        p *= rz_next / rz
        p += z
        rz = rz_next
    residual = float(np.linalg.norm(apply(x) - rhs)) / rhs_norm
    raise ConvergenceError(
        f"implicit wear update: conjugate gradients did not converge in {CG_MAX_ITERATIONS} "
        f"iterations (residual {residual:.1e})"
    )


def _circulant_preconditioner(
    kernel: ElasticKernel, contact: npt.NDArray[np.bool_], wear: FloatArray
) -> Callable[[], Callable[[FloatArray], FloatArray]] | None:
    """Return a factory of the preconditioner of ``C_SS + diag(wear)``, or None (then Jacobi).

    ``wear`` is DN g on the nodes S (``contact``, in their order).  The nodes split in two: where
    DN g is below the compliance's diagonal D_00 (in a late wear update all but a few: the
    median DN g is about 5e-7 D_00 at 65 nodes, the largest 0.5 D_00) C dominates; elsewhere
    the diagonal does and Jacobi (1 / (D_00 + DN g)) serves.  The preconditioner is block
    diagonal over the two parts, so symmetric positive definite, and conjugate gradients stay
    valid.  On the first part it is T. Chan's optimal circulant of the compliance: those nodes
    lie in a box of N x N grid nodes (N = n - 1, a power of two) on which the compliance is the
    block-Toeplitz matrix T of the kernel's offsets; T. Chan's circulant (the one nearest to T in
    the Frobenius norm; T. Chan 1988, level 2 for block-Toeplitz-Toeplitz-block matrices) has the
    first column ``c_ab = sum (1 - |a'|/N)(1 - |b'|/N) t_a'b'`` over a' in {a, a - N} and b' in
    {b, b - N}, and its eigenvalues are T's Rayleigh quotients at the box's Fourier modes, so it
    is positive definite where C is.  The part's DN g enters as its mean over the box.  Its
    inverse is one real FFT pair of the box, restricted to the part.

    Measured (Head 28, late 15 MC updates, S the whole interior): 13-15 iterations per solve at
    65 nodes and 15-17 at 129 against 40-44 and 55-63 with Jacobi alone; a 33-node Hertz-like
    cap (tests/unit/test_wear_update.py): 28-36 against 57-101 for DN g of 0.002-0.2 D_00, and
    Jacobi alone where DN g is 2-200 D_00 (17-61 iterations; the circulant alone took 51-79).
    None where no node is in the first part, or the part does not fit in such a box, or the
    symbol is not positive.  The factory gives each thread its own scratch box.
    """
    n = kernel.n
    size = n - 1
    d00 = kernel.self_compliance
    compliant = np.asarray(wear) < d00
    part = np.zeros(contact.shape, dtype=bool)
    part[contact] = compliant
    rows, cols = np.nonzero(part)
    if rows.size == 0:
        return None
    origin = []
    for index in (rows, cols):
        start = min(int(index.min()), n - size)
        if int(index.max()) >= start + size:
            return None
        origin.append(start)
    i0, j0 = origin
    d = kernel.influence  # offsets -(n - 1)..(n - 1): d[size + a, size + b] is t_ab
    w = 1.0 - np.arange(size) / size
    wa, wb = w[:, None], w[None, :]
    near, far = slice(size, 2 * size), slice(0, size)  # offsets a and a - N for a = 0..N-1
    column = (
        wa * wb * d[near, near]
        + (1.0 - wa) * wb * d[far, near]
        + wa * (1.0 - wb) * d[near, far]
        + (1.0 - wa) * (1.0 - wb) * d[far, far]
    )
    symbol = scipy.fft.rfft2(column).real + float(np.sum(np.asarray(wear)[compliant])) / size**2
    if not (np.all(np.isfinite(symbol)) and symbol.min() > 0.0):
        return None
    inverse = 1.0 / symbol
    mask = part[i0 : i0 + size, j0 : j0 + size]
    jacobi = 1.0 / (d00 + np.asarray(wear, dtype=float))

    def factory() -> Callable[[FloatArray], FloatArray]:
        box = np.zeros((size, size))

        def precondition(r: FloatArray) -> FloatArray:
            box[mask] = r[compliant]
            out = r * jacobi
            out[compliant] = scipy.fft.irfft2(scipy.fft.rfft2(box) * inverse, s=(size, size))[mask]
            return out

        return precondition

    return factory


def _contact_pressure(pressure: FloatArray) -> FloatArray:
    """Return a step's pressure with the rounding-level values (below ``CONTACT_PRESSURE`` p_max) set to 0.

    The pressures Newton leaves at rounding level (about 1e-11 of p_max at a few fluid nodes of
    a cavitation front) are no contact: with them a node's g and its correction would depend on
    rounding (module docstring).
    """
    p = np.asarray(pressure, dtype=float)
    return np.where(p > CONTACT_PRESSURE * p.max(), p, 0.0)


def implicit_cycle_wear(
    pressures: Sequence[FloatArray],
    mobilities: Sequence[FloatArray],
    rotations: npt.ArrayLike,
    dt: float,
    interval: int,
    kernel: ElasticKernel,
    cup_grid: CupGrid,
    head_grid: HeadGrid,
    plans: SamplingPlans | None = None,
) -> tuple[FloatArray, FloatArray, ImplicitCorrection]:
    """Return the per-cycle cup and head wear maps of the linearly implicit update (module docstring).

    Parameters
    ----------
    pressures : sequence of ndarray, shape (n, n)
        Pressure p_k of each step of the periodic cycle (Pa).
    mobilities : sequence of ndarray, shape (n, n)
        ``k_w v_k (R_a/h_eff,k)^a`` of each step (m/(Pa s)): the wear rate per unit pressure.
    rotations : array_like, shape (steps, 3, 3)
        Head-to-cup rotation Q(t_k) of each step.
    dt : float
        Time step (s).
    interval : int
        Cycles DN the update covers.
    kernel : ElasticKernel
        The cup grid's kernel (``deformation(p)``: m from Pa; ``self_compliance``: m/Pa).
    cup_grid, head_grid : CupGrid, HeadGrid
        The two grids.
    plans : SamplingPlans, optional
        Kept sampling plans of the two grids (:mod:`hipwear.wear_sampling`; the same maps).

    Returns
    -------
    cup, head : ndarray
        Wear per cycle (m) on the two grids; ``interval`` times these is the update.
    correction : ImplicitCorrection
        Diagnostics.
    """
    if len(pressures) != len(mobilities) or not pressures:
        raise InvalidParameterError("implicit wear update: one pressure and one mobility map per step needed")
    q = np.asarray(rotations, dtype=float)
    # one step at a time, nothing stacked: at 257 nodes a (steps, n, n) array is 53 MB, and the
    # stacked pressures, mobilities and their products took this update's resident memory 135 MB
    # higher (session 33); the sums are the same additions in the same order as np.sum(axis=0)
    explicit: FloatArray = np.zeros(cup_grid.shape)
    g: FloatArray = np.zeros(cup_grid.shape)
    for p, m in zip(pressures, mobilities, strict=True):
        p_k = _contact_pressure(p)
        m_k = np.asarray(m, dtype=float)
        explicit += m_k * p_k
        g += np.where(p_k > 0.0, m_k, 0.0)
    explicit *= dt
    g *= dt
    contact = g > 0.0
    area = cup_grid.node_area[contact]
    dn = float(interval)
    g_contact = dn * g[contact]
    diag = kernel.self_compliance + g_contact
    # the four solves (the three rigid shifts, then the wear) are independent: two on each core
    # (hipwear._parallel; each with its own padded field, the FFTs release the GIL; the same
    # results on one thread)
    rhs = [cup_grid.r_hat[c][contact] for c in range(3)] + [dn * explicit[contact]]
    solved: list[tuple[FloatArray, int] | None] = [None] * len(rhs)

    circulant = _circulant_preconditioner(kernel, contact, g_contact)

    def jacobi(r: FloatArray) -> FloatArray:
        return r / diag

    def solve(which: tuple[int, ...]) -> None:
        full = np.zeros(cup_grid.shape)
        precondition = jacobi if circulant is None else circulant()

        def apply(x: FloatArray) -> FloatArray:
            full[contact] = x
            u = kernel.deformation(full)
            return np.asarray(u[contact] + g_contact * x)

        for i in which:
            solved[i] = _pcg(apply, rhs[i], precondition)

    run_pair(solve, ((0, 1),), ((2, 3),))
    done = [s for s in solved if s is not None]
    assert len(done) == len(rhs)  # run_pair raised otherwise
    iterations = sum(its for _, its in done)
    shifts = [y for y, _ in done[:3]]
    y_w = done[3][0]
    r_hat = cup_grid.r_hat[:, contact]
    forces = np.array([[float(np.sum(area * r_hat[d] * shifts[c])) for c in range(3)] for d in range(3)])
    target = np.array([float(np.sum(area * r_hat[d] * y_w)) for d in range(3)])
    e = np.linalg.solve(forces, target)
    dp = np.zeros(cup_grid.shape)
    dp[contact] = sum(e[c] * shifts[c] for c in range(3)) - y_w

    acc = CycleWearAccumulator(cup_grid, head_grid, plans)
    for k, (p, m) in enumerate(zip(pressures, mobilities, strict=True)):
        # thresholded again rather than kept from the first loop (a kept list would be the
        # 53 MB stack again at 257 nodes; the threshold costs about 15 us per step at 65)
        p_k = _contact_pressure(p)
        corrected = np.where(p_k > 0.0, np.asarray(m, dtype=float) * np.maximum(p_k + dp, 0.0), 0.0)
        acc.add_step(corrected, q[k], dt)
    cup, head = acc.maps()
    v_explicit = float(np.sum(explicit * cup_grid.node_area))
    v_implicit = float(np.sum(cup * cup_grid.node_area))
    ratio = v_implicit / v_explicit if v_explicit > 0 else 1.0
    dp.setflags(write=False)
    return cup, head, ImplicitCorrection(dp, int(np.count_nonzero(contact)), iterations, ratio)
