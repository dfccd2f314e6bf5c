"""Discrete Reynolds operator on the sphere (model.md 3.1-3.3); evaluates, never iterates.

Dimensionless form of model.md section 5: H = h/c, P = p c^2/(eta omega_0 R^2), omega_0 = 1
rad/s, T = omega_0 t.  Equation (R1) scaled by 12 eta R^2 sin^2(theta) and discretised
conservatively with face-averaged h^3 and upwind wedge faces (first or second order).
Arrays are (n_theta, n_phi); flat node index ``i * n_phi + j``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from ._kernels import reynolds as kern
from ._parallel import run_pair, thread_count
from ._sparse import csr
from .grid import CupGrid, FloatArray

# the row scaling's diagonal in two halves on the two cores from this many rows (257 nodes on)
_SPLIT_ROWS_FROM = 40000
# the Jacobian's triplets in two halves on the two cores from this many rows (session 30)
_SPLIT_TRIPLETS_FROM = 1000

__all__ = ["ReynoldsOperator", "surface_velocity"]


@lru_cache(maxsize=8)
def _interior_mask(n0: int, n1: int) -> np.ndarray:
    """Return the flat mask of the interior nodes of an n0 x n1 grid (read-only)."""
    mask = np.zeros((n0, n1), dtype=bool)
    mask[1:-1, 1:-1] = True
    flat = mask.ravel()
    flat.setflags(write=False)
    return flat


def _check_interior_rows(rows: np.ndarray, shape: tuple[int, ...]) -> None:
    """Raise ValueError unless every flat index in ``rows`` is an interior node of ``shape``.

    The Jacobian kernels read each row's four neighbours without bounds checks.  A mask lookup
    (about 15 us for the 3969 interior nodes at 65) instead of the row and column of every index
    by ``np.divmod`` (about 150 us; a row scaling is computed 600-700 times per wear update).
    """
    if not rows.size:
        return
    n0, n1 = shape
    if rows.min() < 0 or rows.max() >= n0 * n1 or not np.all(_interior_mask(n0, n1)[rows]):
        raise ValueError("jacobian rows must be interior nodes (the kernel reads their neighbours)")


def surface_velocity(theta: FloatArray, phi: FloatArray, omega: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Return the head surface velocity (u_theta, u_phi) / (R omega_0), model.md (R2).

    Parameters
    ----------
    theta, phi : ndarray
        Broadcastable angles (rad).
    omega : ndarray, shape (3,)
        Angular velocity of the head in cup-frame components (rad/s, divided by omega_0 = 1 rad/s).
    """
    wx, wy, wz = (float(w) for w in omega)
    u_theta = wy * np.cos(phi) - wx * np.sin(phi)
    u_phi = wz * np.sin(theta) - (wx * np.cos(phi) + wy * np.sin(phi)) * np.cos(theta)
    return u_theta + 0.0 * theta, u_phi + 0.0 * phi


@dataclass
class ReynoldsOperator:
    """Reynolds residual and Jacobian parts for one grid, angular velocity and time step.

    Parameters
    ----------
    grid : CupGrid
        The cup grid.
    omega : ndarray, shape (3,)
        Head angular velocity, cup frame (rad/s).
    time_step : float or None
        Time step DT (s) of the backward-Euler squeeze term; None for a steady problem.
    second_order : bool
        Second-order upwind wedge faces (model.md 3.3), else first order.
    limiter : bool
        With ``second_order``: limit the face extrapolation by minmod (monotone faces in the
        unresolved inlet; first order at extrema).
    wedge_factor : float
        Multiplier of the wedge term (continuation in eta*omega; 1 for the physical problem).
    """

    grid: CupGrid
    omega: FloatArray
    time_step: float | None = None
    second_order: bool = True
    limiter: bool = False
    wedge_factor: float = 1.0
    _sc: FloatArray = field(init=False, repr=False)
    _sf: FloatArray = field(init=False, repr=False)
    _ft: FloatArray = field(init=False, repr=False)
    _gp: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        g = self.grid
        self.omega = np.asarray(self.omega, dtype=float).reshape(3)
        theta_f = g.theta[:-1] + 0.5 * g.dtheta
        phi_f = g.phi[:-1] + 0.5 * g.dphi
        self._sc = np.ascontiguousarray(g.sin_theta)
        self._sf = np.sin(theta_f)
        # surface_velocity's u_theta at the theta faces and u_phi at the phi faces, each component
        # alone (u_theta does not depend on theta): the same operations in the same order; the
        # operator's set-up 42 against 139 us at 65 nodes (session 43), one operator per time step
        wx, wy, wz = (float(w) for w in self.omega)
        u_theta = wy * np.cos(g.phi) - wx * np.sin(g.phi) + 0.0
        u_phi = (
            wz * np.sin(g.theta)[:, None]
            - (wx * np.cos(phi_f) + wy * np.sin(phi_f))[None, :] * np.cos(g.theta)[:, None]
        )
        self._ft = self._sf[:, None] * u_theta[None, :]
        self._gp = np.ascontiguousarray(u_phi)

    def _coefficients(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float, float, float, int]:
        """Return the kernels' shared arguments (sc, sf, ft, gp, dth, dph, kw, ks, so)."""
        return (
            self._sc,
            self._sf,
            self._ft,
            self._gp,
            self.grid.dtheta,
            self.grid.dphi,
            6.0 * self.wedge_factor,
            self.squeeze_factor,
            self.upwind_order,
        )

    @property
    def upwind_order(self) -> int:
        """Kernel code of the wedge faces: 0 first order, 1 second order, 2 limited second order."""
        if not self.second_order:
            return 0
        return 2 if self.limiter else 1

    @property
    def squeeze_factor(self) -> float:
        """12 / DT for the backward-Euler squeeze term (0 when steady)."""
        return 0.0 if self.time_step is None else 12.0 / self.time_step

    def residual(
        self,
        pressure: FloatArray,
        film: FloatArray,
        film_old: FloatArray | None = None,
        out: FloatArray | None = None,
    ) -> FloatArray:
        """Return r = L - C - S (model.md 3.3) at every node (0 on the boundary).

        Parameters
        ----------
        pressure, film : ndarray, shape (n, n)
            Dimensionless P and H.
        film_old : ndarray or None
            H at the previous time level (needed when ``time_step`` is set).
        """
        if self.time_step is not None and film_old is None:
            raise ValueError("film_old is required when the operator has a time step (squeeze term)")
        out = np.empty_like(pressure) if out is None else out
        ho = film if film_old is None else film_old
        kern.residual(pressure, film, ho, *self._coefficients(), out)
        return out

    @property
    def poiseuille_row_scale(self) -> FloatArray:
        """sin(theta_i) per theta row i: dr/dP = -diag(sin theta) C with C symmetric positive definite.

        dr/dP holds the Poiseuille terms alone (wedge and squeeze depend on H only), and each face
        mobility is shared by the two nodes of its face (``_face_mobilities`` of the kernels);
        the theta terms carry the node's sin(theta) (Eq. R1 scaled by sin^2 theta), the phi terms
        none.  Used by the far-field Cholesky of :mod:`hipwear.ehl` (:mod:`hipwear.cholesky`).
        """
        return self._sc

    def jacobian(
        self, pressure: FloatArray, film: FloatArray, rows: np.ndarray
    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Return (dr/dP, dr/dH) for the interior rows ``rows`` (flat indices) as CSR matrices.

        Both have shape (len(rows), n*n); columns are flat node indices.
        """
        (_, p_col, p_val), d_h = self.jacobian_parts(pressure, film, rows)
        p_ptr = np.arange(0, p_val.size + 1, 5, dtype=np.int64)
        return sp.csr_matrix((p_val, p_col, p_ptr), shape=d_h.shape), d_h

    def jacobian_parts(
        self, pressure: FloatArray, film: FloatArray, rows: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray, FloatArray], sp.csr_matrix]:
        """Return :meth:`jacobian` with dr/dP as triplets (row position, flat column, value).

        Five entries per row, rows in the order of ``rows``: the coordinate form of the CSR
        dr/dP, without building it.
        """
        halves = self._triplet_halves(pressure, film, rows)
        if len(halves) == 1:
            _, (pr, pc, pv, *_) = halves[0]
        else:
            (_, first), (h, second) = halves
            pr = np.concatenate([first[0], second[0] + h])
            pc = np.concatenate([first[1], second[1]])
            pv = np.concatenate([first[2], second[2]])
        return (pr, pc, pv), self._film_jacobian(halves, rows.size, film.size)

    def jacobian_reduced(
        self,
        pressure: FloatArray,
        film: FloatArray,
        rows: np.ndarray,
        to_red: np.ndarray,
        positions: np.ndarray,
    ) -> tuple[tuple[np.ndarray, np.ndarray, FloatArray], sp.csr_matrix]:
        """Return :meth:`jacobian_parts` with dr/dP's triplets in the Newton system's numbering.

        An entry of row position r and flat column c becomes (``positions[r]``, ``to_red[c]``);
        columns with ``to_red[c] < 0`` (boundary nodes, P = 0) are dropped.  The same entries, in
        the same order, as mapping :meth:`jacobian_parts`'s triplets with NumPy, computed and
        written in one compiled pass (:func:`hipwear._kernels.reynolds.jacobian_reduced_rows`; no
        triplet arrays) per linearisation (:meth:`hipwear.newton.NewtonSolver.linearise`).  From
        ``_SPLIT_TRIPLETS_FROM`` rows, with two threads, the rows in two halves on the two cores.
        """
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        _check_interior_rows(rows, film.shape)
        to_red = np.ascontiguousarray(to_red, dtype=np.int64)
        positions = np.ascontiguousarray(positions, dtype=np.int64)
        n_rows = rows.size
        size_p, size_h = kern.triplet_capacity(n_rows)
        small = max(film.size, size_h) < np.iinfo(np.int32).max  # scipy keeps int32 indices then
        index = np.int32 if small else np.int64
        counts = np.zeros(n_rows + 1, dtype=index)
        p_row, p_col, p_val = np.empty(size_p, np.int64), np.empty(size_p, np.int64), np.empty(size_p)
        h_col, h_val = np.empty(size_h, index), np.empty(size_h)
        args = (pressure, film, *self._coefficients())

        def fill_rows(lo: int, hi: int, at_p: int, at_h: int) -> tuple[int, int]:
            # rows[lo:hi], written from slots at_p (dr/dP) and at_h (dr/dH)
            return kern.jacobian_reduced_rows(
                *args,
                rows[lo:hi],
                lo,
                to_red,
                positions,
                p_row[at_p:],
                p_col[at_p:],
                p_val[at_p:],
                counts,
                h_col[at_h:],
                h_val[at_h:],
            )

        if n_rows < _SPLIT_TRIPLETS_FROM or thread_count() == 1:  # one call: the same entries
            kp, kh = fill_rows(0, n_rows, 0, 0)
        else:
            # two halves on the two cores (each row's entries depend on that row alone), the second
            # written from its largest possible start and moved down after the first's entries
            h = n_rows // 2
            first_p, first_h = kern.triplet_capacity(h)
            slots = [(0, 0), (0, 0)]

            def fill(k: int) -> None:
                slots[k] = fill_rows(0, h, 0, 0) if k == 0 else fill_rows(h, n_rows, first_p, first_h)

            run_pair(fill, (0,), (1,))
            (kp, kh), (kp2, kh2) = slots
            for part in (p_row, p_col, p_val):
                kern.move_down(part, kp, first_p, kp2)
            for film_part in (h_col, h_val):
                kern.move_down(film_part, kh, first_h, kh2)
            kp, kh = kp + kp2, kh + kh2
        h_ptr = np.cumsum(counts, dtype=index)
        d_h = csr(h_val[:kh], h_col[:kh], h_ptr, (n_rows, film.size))
        return (p_row[:kp], p_col[:kp], p_val[:kp]), d_h

    def _triplet_halves(
        self, pressure: FloatArray, film: FloatArray, rows: np.ndarray
    ) -> list[tuple[int, tuple[np.ndarray, ...]]]:
        """Return the triplets of :func:`hipwear._kernels.reynolds.jacobian_triplets` for ``rows``.

        As (first row position, arrays): one part or, from ``_SPLIT_TRIPLETS_FROM`` rows, two
        halves computed on the two cores (each row's entries depend on that row alone).
        """
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        _check_interior_rows(rows, film.shape)
        args = (pressure, film, *self._coefficients())
        if rows.size < _SPLIT_TRIPLETS_FROM:
            part = kern.empty_triplets(rows.size)
            kern.jacobian_triplets(*args, rows, *part)
            return [(0, part)]
        h = rows.size // 2
        first, second = kern.empty_triplets(h), kern.empty_triplets(rows.size - h)
        run_pair(kern.jacobian_triplets, (*args, rows[:h], *first), (*args, rows[h:], *second))
        return [(0, first), (h, second)]

    @staticmethod
    def _film_jacobian(
        halves: list[tuple[int, tuple[np.ndarray, ...]]], n_rows: int, n2: int
    ) -> sp.csr_matrix:
        """Return dr/dH in compressed rows from the triplet parts of :meth:`_triplet_halves`.

        The kernel writes the rows in order and a packed variable number of dr/dH entries per
        row: compressed rows directly (repeated columns in a row add up, as in any CSR product).
        """
        size = sum(part[3].size for _, part in halves)
        small = max(n2, size) < np.iinfo(np.int32).max  # scipy keeps int32 indices then
        index = np.int32 if small else np.int64
        counts = np.zeros(n_rows + 1, dtype=index)
        h_col = np.empty(size, dtype=index)
        h_val = np.empty(size)
        k = 0
        for offset, (_, _, _, hr, hc, hv) in halves:
            k = kern.pack_film_triplets(hr, hc, hv, offset, counts, h_col, h_val, k)
        h_ptr = np.cumsum(counts, dtype=index)
        return csr(h_val[:k], h_col[:k], h_ptr, (n_rows, n2))

    def jacobian_diagonal(
        self, pressure: FloatArray, film: FloatArray, rows: np.ndarray, self_compliance: float
    ) -> FloatArray:
        """Return dr_ii/dP_ii + D00 dr_ii/dH_ii for the interior rows ``rows`` (flat indices).

        The diagonal of :meth:`jacobian`'s dr/dP plus ``self_compliance`` (dimensionless D00, the
        film change at a node per unit P there) times the diagonal of its dr/dH, without assembling
        either matrix: the row scaling of the semismooth system (:mod:`hipwear.ehl`).
        """
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        _check_interior_rows(rows, film.shape)
        out = np.empty(rows.size)
        args = (pressure, film, *self._coefficients())
        d00 = float(self_compliance)
        if rows.size < _SPLIT_ROWS_FROM:
            kern.jacobian_diagonal(*args, rows, d00, out)
            return out
        h = rows.size // 2  # two halves of the rows on the two cores (read-only inputs)
        run_pair(kern.jacobian_diagonal, (*args, rows[:h], d00, out[:h]), (*args, rows[h:], d00, out[h:]))
        return out
