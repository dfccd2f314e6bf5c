"""Right-preconditioned restarted GMRES for the Newton directions of :mod:`hipwear.newton`.

Flexible GMRES (Saad 1993, SIAM J Sci Comput 14:461; Saad, *Iterative Methods for Sparse
Linear Systems*, 2nd ed., algorithm 9.6) with modified Gram-Schmidt and Givens rotations (one
compiled Arnoldi step, :func:`hipwear._kernels.krylov.arnoldi_step`).  With
the preconditioner on the right, the Arnoldi least-squares residual is the residual of the
system itself, so the convergence test needs no extra operator application, and the start is
x0 = 0: the first iterate is the best multiple of M b, at least as good as the start M b.

Why not ``scipy.sparse.linalg.gmres``: it preconditions on the left, tests the preconditioned
residual inside a cycle and then the true one after it with one more operator application, and
needs ``b - A x0`` for a nonzero start.  For the Newton directions of the EHL solver, whose
preconditioner is nearly exact (1-3 iterations), that made 9.4 operator and 6.8 preconditioner
applications per solve where this needs 2-4 of each (65 nodes, Head 28, a wear update:
measured, see docs/performance-log.md, session 12).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._kernels.krylov import arnoldi_step
from .grid import FloatArray

__all__ = ["GmresResult", "gmres"]

Operator = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class GmresResult:
    """Outcome of :func:`gmres`.

    Attributes
    ----------
    x : ndarray
        The approximate solution.
    converged : bool
        Whether ||b - A x|| <= rtol ||b|| (the least-squares estimate, exact up to rounding).
    iterations : int
        Arnoldi steps taken over all cycles (one operator and one preconditioner application
        each).
    residual : float
        The last residual estimate relative to ||b||.
    image : ndarray or None
        L x for the linear map L of ``gmres``'s ``image`` argument (None without it, or when
        b = 0).
    """

    x: FloatArray
    converged: bool
    iterations: int
    residual: float
    image: FloatArray | None = None


def gmres(
    matvec: Operator,
    psolve: Operator,
    b: FloatArray,
    *,
    rtol: float,
    restart: int,
    maxiter: int,
    image: Callable[[], FloatArray] | None = None,
) -> GmresResult:
    """Solve A x = b by restarted right-preconditioned (flexible) GMRES from x0 = 0.

    Parameters
    ----------
    matvec : callable
        v -> A v.
    psolve : callable
        v -> M^-1 v, an approximate inverse of A (it may change between calls: flexible GMRES
        keeps the preconditioned vectors).
    b : ndarray (n,)
        Right-hand side.
    rtol : float
        Relative residual tolerance, in (0, 1).
    restart : int
        Arnoldi steps per cycle (>= 1).
    maxiter : int
        Cycles at most (>= 1).
    image : callable, optional
        () -> L v for the v of the latest ``matvec`` call, L a linear map that ``matvec``
        computes on the way (the Newton solver: the film change of a direction, whose
        deformation the operator applies).  x is a combination of the preconditioned vectors
        that ``matvec`` was applied to, so L x is the same combination of their images, without
        applying L to x (the result's ``image``; equal to L x up to rounding).

    Returns
    -------
    GmresResult
    """
    if not (0.0 < rtol < 1.0) or restart < 1 or maxiter < 1:
        raise ValueError(
            f"gmres needs 0 < rtol < 1, restart >= 1 and maxiter >= 1 (got {rtol}, {restart}, {maxiter})"
        )
    b = np.asarray(b, dtype=float)
    n = b.size
    x = np.zeros(n)
    bnorm = float(np.linalg.norm(b))
    if bnorm == 0.0:
        return GmresResult(x, True, 0, 0.0)
    images: FloatArray | None = None  # L of each preconditioned vector, and L x
    image_x: FloatArray | None = None
    target = rtol * bnorm
    r = b.copy()
    beta = bnorm
    total = 0
    basis = np.empty((restart + 1, n))
    precond = np.empty((restart, n))
    for cycle in range(maxiter):
        if cycle > 0:
            r = b - matvec(x)
            beta = float(np.linalg.norm(r))
            if beta <= target:
                return GmresResult(x, True, total, beta / bnorm, image_x)
        hess = np.zeros((restart + 1, restart))
        cs = np.zeros(restart)
        sn = np.zeros(restart)
        g = np.zeros(restart + 1)
        g[0] = beta
        basis[0] = r / beta
        used = 0
        for j in range(restart):
            precond[j] = psolve(basis[j])
            w = matvec(precond[j])
            if image is not None:
                lv = image()
                if images is None:
                    images = np.empty((restart, lv.size))
                    image_x = np.zeros(lv.size)
                images[j] = lv
            w = np.ascontiguousarray(w, dtype=float)
            # Gram-Schmidt against the basis and the Givens rotation of column j, compiled
            h_next, denom = arnoldi_step(w, basis, hess, cs, sn, g, j)
            if denom == 0.0:  # A M v = 0: singular operator; stop with what the cycle has
                break
            total += 1
            used = j + 1
            # h_next ~ 0: the Krylov space holds the solution (happy breakdown)
            if abs(g[j + 1]) <= target or h_next <= 1e-14 * denom:
                break
            basis[j + 1] = w / h_next
        if used == 0:
            break
        y = np.zeros(used)
        for i in range(used - 1, -1, -1):  # back substitution on the rotated Hessenberg matrix
            y[i] = (g[i] - float(np.dot(hess[i, i + 1 : used], y[i + 1 :]))) / hess[i, i]
        x += precond[:used].T @ y
        if images is not None and image_x is not None:
            image_x += images[:used].T @ y
        estimate = abs(g[used])
        if estimate <= target:
            return GmresResult(x, True, total, estimate / bnorm, image_x)
    residual = float(np.linalg.norm(b - matvec(x))) / bnorm
    return GmresResult(x, residual <= rtol, total, residual, image_x)
