"""Elastic deformation: layered-sphere Legendre compliances and the ESDC cell kernel (model.md 6).

Two layers of the model:

* :func:`legendre_compliance` / :func:`combined_compliance`: the radial compliance G_n (m/Pa) of one
  body, or of cup + head, for a zonal pressure p_n P_n(cos gamma): delta = G_n p_n P_n, > 0 opens the
  gap (model.md 6.2).  The layered cup (CoCr wall + support layer + rigid bonded backing) and the
  solid head are solved per degree as small linear systems in the scaled radii r*_m, stable up to
  n ~ 2e4; the half-space limit is G_n^B = 2 (1 - nu^2) R / (E (n + 1/2)) per body.
* :class:`ElasticKernel`: the equal-area-cap cell kernel of model.md 6.3 on a :class:`CupGrid`,
  evaluated at the mean latitude theta_m = 90 deg (ESDC, model.md 6.1), and its zero-padded real FFT,
  so that the deformation of a pressure field is one linear convolution.

For both bodies G_1 := 0 (model.md 6.2): a cos(gamma) displacement is a rigid translation that the
eccentricity absorbs.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft

from ._kernels.legendre import legendre_series, legendre_table
from ._parallel import run_pair
from .errors import InvalidParameterError
from .grid import CupGrid, FloatArray
from .params import Geometry, Material

__all__ = [
    "BODIES",
    "KERNEL_KINDS",
    "ElasticKernel",
    "cap_amplitudes",
    "cap_cell_kernel",
    "cell_kernel_degrees",
    "combined_compliance",
    "lanczos_factors",
    "legendre_compliance",
]

BODIES = ("cup", "head", "cup_halfspace", "head_halfspace")
KERNEL_KINDS = ("layered", "halfspace")

#: Degree cut-off constant of the cell kernel, Nmax = ceil(_NMAX_RHO / rho) (model.md 6.3).
_NMAX_RHO = 60.0


def _lame(modulus_gpa: float, poisson: float) -> tuple[float, float]:
    """Return the Lame constants (lambda, mu) in Pa of a modulus in GPa and a Poisson ratio."""
    e = modulus_gpa * 1e9
    return e * poisson / ((1 + poisson) * (1 - 2 * poisson)), e / (2 * (1 + poisson))


def _check_n_max(n_max: int) -> int:
    if isinstance(n_max, bool) or not isinstance(n_max, (int, np.integer)) or n_max < 0:
        raise InvalidParameterError(f"n_max must be a non-negative integer (Legendre degree), got {n_max!r}")
    return int(n_max)


# --------------------------------------------------------------------------- layered sphere, n >= 2


def _basis(n: FloatArray, lam: float, mu: float, r: float, r_in: float, r_out: float) -> FloatArray:
    """Rows U, V, S, T of the four homogeneous solutions of one layer at radius r (model.md 6.2).

    Parameters
    ----------
    n : (N,) degrees, n >= 2
    lam, mu : Lame constants of the layer (Pa)
    r : radius of evaluation (m), r_in <= r <= r_out
    r_in, r_out : layer radii (m), giving the scaled radii r*_m (outer for k_m > 0, inner for k_m < 0)

    Returns
    -------
    (N, 4, 4) array: [:, row, m] with rows (U, V, S, T) per unit amplitude A_m; U, V in m per unit
    A_m, S, T in Pa per unit A_m (times 1 m).
    """
    k = np.stack([n - 1.0, n + 1.0, -n, -n - 2.0], axis=-1)
    b = np.stack(
        [
            1.0 / n,
            ((n + 3) * lam + (n + 5) * mu) / ((n + 1) * ((lam + mu) * n - 2 * mu)),
            -((n - 2) * lam + (n - 4) * mu) / (n * ((lam + mu) * n + lam + 3 * mu)),
            -1.0 / (n + 1),
        ],
        axis=-1,
    )
    log_ratio = np.array([math.log(r / r_out)] * 2 + [math.log(r / r_in)] * 2)
    f = np.exp(k * log_ratio)  # (r / r*_m)^k_m <= 1: no overflow, harmless underflow to 0
    nn1 = (n * (n + 1.0))[:, None]
    rows = np.empty((n.size, 4, 4))
    rows[:, 0, :] = f
    rows[:, 1, :] = b * f
    rows[:, 2, :] = (lam * (k + 2.0 - nn1 * b) + 2.0 * mu * k) * f / r
    rows[:, 3, :] = mu * (1.0 + (k - 1.0) * b) * f / r
    return rows


def _row_scale(n: FloatArray, mu_ref: float, r_ref: float) -> FloatArray:
    """Scales that make the U, V, S, T equations O(1): (1, n, r/(mu n), r/(mu n)), shape (N, 4)."""
    s = r_ref / (mu_ref * n)
    return np.stack([np.ones_like(n), n, s, s], axis=-1)


def _cup_layered(n: FloatArray, geometry: Geometry, material: Material) -> FloatArray:
    """G_n^cup (m/Pa), n >= 2: wall + support + rigid bonded backing (8 unknowns), or wall + rigid back."""
    a, b, c = geometry.cup_radius_m, geometry.cup_outer_radius_m, geometry.support_outer_radius_m
    lam1, mu1 = _lame(material.cup_modulus, material.cup_poisson)
    sc = _row_scale(n, mu1, a)
    inner = _basis(n, lam1, mu1, a, a, b)
    wall_b = _basis(n, lam1, mu1, b, a, b)
    if geometry.support_thickness == 0.0:
        m = np.zeros((n.size, 4, 4))
        m[:, 0:2, :] = inner[:, 2:4, :] * sc[:, 2:4, None]  # S = -1, T = 0 at r = a
        m[:, 2:4, :] = wall_b[:, 0:2, :] * sc[:, 0:2, None]  # U = V = 0 at r = b
        rhs = np.zeros((n.size, 4))
        rhs[:, 0] = -sc[:, 2]
        amp = np.linalg.solve(m, rhs[..., None])[..., 0]
        return np.einsum("nm,nm->n", inner[:, 0, :], amp)
    lam2, mu2 = _lame(material.support_modulus, material.support_poisson)
    sup_b = _basis(n, lam2, mu2, b, b, c)
    sup_c = _basis(n, lam2, mu2, c, b, c)
    m = np.zeros((n.size, 8, 8))
    m[:, 0:2, 0:4] = inner[:, 2:4, :] * sc[:, 2:4, None]  # S = -1, T = 0 at r = a
    m[:, 2:6, 0:4] = wall_b * sc[:, :, None]  # U, V, S, T continuous at r = b
    m[:, 2:6, 4:8] = -sup_b * sc[:, :, None]
    m[:, 6:8, 4:8] = sup_c[:, 0:2, :] * sc[:, 0:2, None]  # U = V = 0 at r = c (rigid bone)
    rhs = np.zeros((n.size, 8))
    rhs[:, 0] = -sc[:, 2]
    amp = np.linalg.solve(m, rhs[..., None])[..., 0]
    return np.einsum("nm,nm->n", inner[:, 0, :], amp[:, 0:4])


def _head_solid(n: FloatArray, geometry: Geometry, material: Material) -> FloatArray:
    """G_n^head (m/Pa), n >= 2: solid sphere, regular exponents n-1, n+1; G = -U(R_h)."""
    r = geometry.head_radius_m
    lam, mu = _lame(material.head_modulus, material.head_poisson)
    rows = _basis(n, lam, mu, r, r, r)[:, :, 0:2]  # k = n-1, n+1 with r* = R_h
    sc = _row_scale(n, mu, r)
    m = rows[:, 2:4, :] * sc[:, 2:4, None]
    rhs = np.zeros((n.size, 2))
    rhs[:, 0] = -sc[:, 2]
    amp = np.linalg.solve(m, rhs[..., None])[..., 0]
    return -np.einsum("nm,nm->n", rows[:, 0, :], amp)


# --------------------------------------------------------------------------- n = 0 (Lame)


def _cup_n0(geometry: Geometry, material: Material) -> float:
    """G_0^cup (m/Pa): U = A r + C r^-2 per layer, S = (3 lam + 2 mu) A - 4 mu C r^-3 (model.md 6.2)."""
    a, b, c = geometry.cup_radius_m, geometry.cup_outer_radius_m, geometry.support_outer_radius_m
    lam1, mu1 = _lame(material.cup_modulus, material.cup_poisson)

    def rows(lam: float, mu: float, r: float, r_in: float, r_out: float) -> FloatArray:
        # unknowns scaled as U = A (r / r_out) + C (r / r_in)^-2
        fa, fc = r / r_out, (r / r_in) ** -2
        return np.array([[fa, fc], [(3 * lam + 2 * mu) * fa / r, -4 * mu * fc / r]])

    s = a / mu1  # S rows scaled to O(1)
    if geometry.support_thickness == 0.0:
        m = np.array([rows(lam1, mu1, a, a, b)[1] * s, rows(lam1, mu1, b, a, b)[0]])
        amp = np.linalg.solve(m, np.array([-s, 0.0]))
        return float(rows(lam1, mu1, a, a, b)[0] @ amp)
    lam2, mu2 = _lame(material.support_modulus, material.support_poisson)
    m = np.zeros((4, 4))
    m[0, 0:2] = rows(lam1, mu1, a, a, b)[1] * s
    m[1, 0:2] = rows(lam1, mu1, b, a, b)[0]
    m[1, 2:4] = -rows(lam2, mu2, b, b, c)[0]
    m[2, 0:2] = rows(lam1, mu1, b, a, b)[1] * s
    m[2, 2:4] = -rows(lam2, mu2, b, b, c)[1] * s
    m[3, 2:4] = rows(lam2, mu2, c, b, c)[0]
    amp = np.linalg.solve(m, np.array([-s, 0.0, 0.0, 0.0]))
    return float(rows(lam1, mu1, a, a, b)[0] @ amp[0:2])


# --------------------------------------------------------------------------- public compliances


def _halfspace(n_max: int, radius: float, modulus_gpa: float, poisson: float) -> FloatArray:
    n = np.arange(n_max + 1, dtype=float)
    return 2.0 * (1.0 - poisson**2) * radius / (modulus_gpa * 1e9 * (n + 0.5))


def legendre_compliance(n_max: int, geometry: Geometry, material: Material, body: str) -> FloatArray:
    """Radial compliance G_n of one body for n = 0..n_max (model.md 6.2).

    Parameters
    ----------
    n_max : int
        Highest Legendre degree (>= 0).
    geometry, material : Geometry, Material
        Radii (R_h, R_c, wall and support outer radii) and elastic constants.
    body : {"cup", "head", "cup_halfspace", "head_halfspace"}
        ``"cup"``: CoCr wall R_c..R_c + wall, support layer, rigid bonded backing (U = V = 0); with
        ``support_thickness = 0`` the wall is bonded directly to the rigid backing.  ``"head"``: solid
        sphere R_h, G_0 = R_h (1 - 2 nu)/E.  ``"*_halfspace"``: G_n^B = 2 (1 - nu^2) R / (E (n + 1/2))
        with the body's own radius (R_c for the cup, R_h for the head) and constants.

    Returns
    -------
    ndarray (n_max + 1,)
        G_n in m/Pa, > 0 (pressure opens the gap); G_1 = 0 for every body (rigid translation).
    """
    n_max = _check_n_max(n_max)
    if body not in BODIES:
        raise InvalidParameterError(f"body must be one of {', '.join(BODIES)}, got {body!r}")
    if body == "cup_halfspace":
        g = _halfspace(n_max, geometry.cup_radius_m, material.cup_modulus, material.cup_poisson)
    elif body == "head_halfspace":
        g = _halfspace(n_max, geometry.head_radius_m, material.head_modulus, material.head_poisson)
    else:
        g = np.empty(n_max + 1)
        n = np.arange(2, n_max + 1, dtype=float)
        if body == "cup":
            g[0] = _cup_n0(geometry, material)
            g[2:] = _cup_layered(n, geometry, material)
        else:
            g[0] = geometry.head_radius_m * (1 - 2 * material.head_poisson) / (material.head_modulus * 1e9)
            g[2:] = _head_solid(n, geometry, material)
    if n_max >= 1:
        g[1] = 0.0
    return g


def combined_compliance(n_max: int, geometry: Geometry, material: Material, kind: str) -> FloatArray:
    """Compliance G_n of the bearing (cup + head) for n = 0..n_max, m/Pa (model.md 6.2).

    Parameters
    ----------
    kind : {"layered", "halfspace"}
        ``"layered"``: G_n^cup (layered) + G_n^head (solid).  ``"halfspace"``: the Boussinesq
        half-space of the two metals, G_n^B = 8 R / (E' (2n + 1)) with R = R_h (the thin-film radius,
        model.md section 0) and E' from :attr:`Material.equivalent_modulus_pa`; this is the Legendre
        content of the chord-distance kernel 2 / (pi E' 2R sin(gamma/2)) per unit force.  (The sum of
        the two ``*_halfspace`` bodies differs from it by c/(2 R_h) ~ 7e-4 because the cup uses R_c.)

    Returns
    -------
    ndarray (n_max + 1,), G_1 = 0.
    """
    n_max = _check_n_max(n_max)
    if kind not in KERNEL_KINDS:
        raise InvalidParameterError(f"kind must be one of {', '.join(KERNEL_KINDS)}, got {kind!r}")
    if kind == "layered":
        return legendre_compliance(n_max, geometry, material, "cup") + legendre_compliance(
            n_max, geometry, material, "head"
        )
    n = np.arange(n_max + 1, dtype=float)
    g = 8.0 * geometry.head_radius_m / (material.equivalent_modulus_pa * (2.0 * n + 1.0))
    if n_max >= 1:
        g[1] = 0.0
    return g


# --------------------------------------------------------------------------- cell kernel (6.3)


def cap_amplitudes(one_minus_cos_rho: float, n_max: int) -> FloatArray:
    """Legendre amplitudes q_n (n = 0..n_max) of unit pressure on a polar cap of half-angle rho.

    q_0 = (1 - cos rho)/2, q_n = [P_{n-1}(cos rho) - P_{n+1}(cos rho)]/2 (model.md 6.3), so that the
    cap pressure is sum_n q_n P_n(cos gamma).  ``one_minus_cos_rho`` is passed directly to keep the
    cap area exact for small caps.
    """
    x = np.array([1.0 - one_minus_cos_rho])
    p = np.empty((1, n_max + 2))
    legendre_table(x, p)
    q = np.empty(n_max + 1)
    q[0] = 0.5 * one_minus_cos_rho
    q[1:] = 0.5 * (p[0, 0:n_max] - p[0, 2 : n_max + 2])
    return q


def lanczos_factors(n_max: int) -> FloatArray:
    """Lanczos sigma factors s_n = sinc(n / (n_max + 1)), n = 0..n_max (model.md 6.3)."""
    return np.sinc(np.arange(n_max + 1) / (n_max + 1.0))


def _cell_cap(grid: CupGrid) -> tuple[float, float]:
    """Return (1 - cos rho, rho) of the equal-area cap of a grid cell at theta_m = 90 deg."""
    one_minus_cos_rho = grid.dtheta * grid.dphi / (2.0 * math.pi)  # sin(theta_m) = 1
    return one_minus_cos_rho, 2.0 * math.asin(math.sqrt(0.5 * one_minus_cos_rho))


def cell_kernel_degrees(grid: CupGrid) -> int:
    """Nmax = ceil(60 / rho) of the cell kernel of ``grid`` (model.md 6.3; 8666 for 257 nodes)."""
    return math.ceil(_NMAX_RHO / _cell_cap(grid)[1])


def cap_cell_kernel(grid: CupGrid, compliance: FloatArray) -> FloatArray:
    """Equal-area-cap cell kernel for given compliances G_n (model.md 6.3).

    Parameters
    ----------
    grid : CupGrid
        Grid (only n and the spacings are used; Dtheta = Dphi).
    compliance : ndarray (Nmax + 1,)
        G_n, m/Pa, n = 0..Nmax; the Lanczos factors use this Nmax.

    Returns
    -------
    ndarray (2n - 1, 2n - 1), read-only
        D[i' + n - 1, j' + n - 1] = sum_n s_n G_n q_n P_n(cos(i' Dtheta) cos(j' Dphi)) (m per Pa on
        the cell at theta_m = 90 deg).  Only the n(n + 1)/2 distinct offsets 0 <= j' <= i' are summed.
    """
    n = grid.n
    if not math.isclose(grid.dtheta, grid.dphi, rel_tol=1e-14):
        raise InvalidParameterError("the ESDC kernel needs equal theta and phi spacings")
    g = np.asarray(compliance, dtype=float)
    n_deg = g.size - 1
    one_minus_cos_rho, _ = _cell_cap(grid)
    coef = lanczos_factors(n_deg) * g * cap_amplitudes(one_minus_cos_rho, n_deg)
    ii, jj = np.tril_indices(n)
    x = np.cos(ii * grid.dtheta) * np.cos(jj * grid.dphi)
    vals = np.empty(x.size)
    legendre_series(x, coef, vals)
    quad = np.empty((n, n))
    quad[ii, jj] = vals
    quad[jj, ii] = vals
    full = np.empty((2 * n - 1, 2 * n - 1))
    full[n - 1 :, n - 1 :] = quad
    full[: n - 1, n - 1 :] = quad[:0:-1, :]
    full[:, : n - 1] = full[:, : n - 1 : -1]
    full.setflags(write=False)
    return full


def _geometry_key(geometry: Geometry, material: Material) -> tuple[float, ...]:
    """Everything the kernel depends on (not the inclination), as a hashable tuple."""
    return (
        float(geometry.head_diameter),
        float(geometry.diametral_clearance),
        float(geometry.cup_wall_thickness),
        float(geometry.support_thickness),
        float(material.head_modulus),
        float(material.head_poisson),
        float(material.cup_modulus),
        float(material.cup_poisson),
        float(material.support_modulus),
        float(material.support_poisson),
    )


# scipy.fft's own transforms (pocketfft) called without the public wrappers: their dispatch, the
# zero-padded copies and the fresh outputs cost as much as the transforms at 65 nodes.  Session 19,
# one deformation (before the 2n - 2 length): 0.65 -> 0.49 ms at 65 nodes, 1.9 -> 1.25 ms at 129;
# the same bits (docs/performance-log.md).  A private module, so it is used only after it reproduced
# the public path exactly on a test field (:func:`_direct_fft_works`); any other scipy falls back
# to the public wrappers.
try:  # pragma: no cover - depends on the installed scipy
    from scipy.fft._pocketfft import pypocketfft as _pocketfft
except ImportError:  # pragma: no cover
    _pocketfft = None
_DIRECT_FFT: list[bool] = []  # the self-test's verdict, once per process
_NORM_NONE, _NORM_BY_N = 0, 2  # pocketfft's inorm codes: no scaling, 1/n


def _direct_convolution(p: FloatArray, kernel_q: np.ndarray, cols: int) -> FloatArray:
    """Return the (n, cols) linear convolution of ``p`` with the kernel transform ``kernel_q``.

    The pruned transforms of :meth:`ElasticKernel.deformation` by pocketfft directly: real row
    transforms of the n zero-padded pressure rows, complex column transforms over all ``rows``
    of the padded spectrum (its last rows zero), the product, the inverse column transforms and
    the inverse real row transforms of the first n rows.  Fresh buffers per call (thread-safe).
    """
    assert _pocketfft is not None
    n = p.shape[0]
    rows, m = kernel_q.shape
    padded = np.zeros((n, cols))
    padded[:, : p.shape[1]] = p
    spectrum = np.empty((rows, m), dtype=complex)
    _pocketfft.r2c(padded, (1,), True, _NORM_NONE, spectrum[:n], 1)
    spectrum[n:] = 0.0
    _pocketfft.c2c(spectrum, (0,), True, _NORM_NONE, spectrum, 1)
    np.multiply(spectrum, kernel_q, out=spectrum)
    _pocketfft.c2c(spectrum, (0,), False, _NORM_BY_N, spectrum, 1)
    full = np.empty((n, cols))
    _pocketfft.c2r(spectrum[:n], (1,), cols, False, _NORM_BY_N, full, 1)
    return full


def _direct_fft_works() -> bool:
    """Return whether :func:`_direct_convolution` reproduces the public scipy.fft path exactly."""
    if not _DIRECT_FFT:
        ok = False
        if _pocketfft is not None:
            rng = np.random.default_rng(7)
            n, size = 9, 18
            p = rng.random((n, n))
            kernel_q = scipy.fft.rfft2(rng.random((size, size)))
            spectrum = scipy.fft.fft(scipy.fft.rfft(p, n=size, axis=1), n=size, axis=0) * kernel_q
            expect = scipy.fft.irfft(scipy.fft.ifft(spectrum, axis=0)[:n], n=size, axis=1)
            try:
                ok = bool(np.array_equal(_direct_convolution(p, kernel_q, size), expect))
            except (TypeError, ValueError, RuntimeError, AttributeError):
                ok = False
        _DIRECT_FFT.append(ok)
    return _DIRECT_FFT[0]


_CACHE: OrderedDict[tuple[Any, ...], ElasticKernel] = OrderedDict()
_CACHE_SIZE = 12
# from this grid on, each axis pass of the deformation FFT runs in two halves on the two cores
# (:mod:`hipwear._parallel`; session 10, per call: 4.9 -> 4.5 ms at 257 nodes, 34.6 -> 22.5 ms at
# 513; at 129 no gain: 1.25-1.39 against 1.33-1.50 ms)
_SPLIT_FFT_FROM = 257
_CACHE_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class ElasticKernel:
    """ESDC cell kernel of a cup grid and its FFT (model.md 6.1, 6.3).

    Build with :meth:`build`; instances are cached and shared (all arrays read-only, no mutable
    buffers, so :meth:`deformation` is thread-safe).

    Attributes
    ----------
    n : int
        Grid nodes per side.
    kind : str
        ``"layered"`` or ``"halfspace"`` (see :func:`combined_compliance`).
    influence : ndarray (2n - 1, 2n - 1)
        ``influence[i' + n - 1, j' + n - 1]``: radial deformation (m, > 0 opens the gap) at grid offset
        (i', j') from unit pressure (1 Pa) on one cell centred at theta_m = 90 deg, modelled as the
        equal-area cap cos(rho) = 1 - Dtheta Dphi / (2 pi):
        D = sum_{n <= Nmax} s_n G_n q_n P_n(cos(i' Dtheta) cos(j' Dphi)), Nmax = ceil(60 / rho).
    self_compliance : float
        ``influence[n - 1, n - 1]`` (m/Pa), the D_00 of the boundary-film update (model.md section 2).
    n_degrees : int
        Nmax, the highest degree of the sum.
    fft_shape : tuple of int
        Padded transform size (L, L): L = 2n - 2 for a kernel even in both offsets (every cap-cell
        kernel: D(i', j') = D(-i', j') = D(i', -j')), else next_fast_len(2n - 1, real=True).
    """

    n: int
    kind: str
    influence: FloatArray = field(repr=False)
    n_degrees: int
    fft_shape: tuple[int, int]
    _kernel_q: np.ndarray = field(repr=False)

    @property
    def self_compliance(self) -> float:
        """D_00 (m/Pa): deformation at a cell from unit pressure on that cell."""
        return float(self.influence[self.n - 1, self.n - 1])

    @classmethod
    def build(cls, grid: CupGrid, geometry: Geometry, material: Material, kind: str) -> ElasticKernel:
        """Return the (cached) kernel of ``grid`` for the bearing's compliance of ``kind``.

        The kernel does not depend on the cup inclination, so grids that differ only in
        inclination share one kernel.  Cost: one Legendre series of Nmax ~ 60/rho degrees at the
        n(n + 1)/2 distinct offsets (the quadrant, and i' <-> j' since Dtheta = Dphi).
        """
        if not isinstance(grid, CupGrid):
            raise InvalidParameterError(f"grid must be a CupGrid, got {type(grid).__name__}")
        if kind not in KERNEL_KINDS:
            raise InvalidParameterError(f"kind must be one of {', '.join(KERNEL_KINDS)}, got {kind!r}")
        key = (grid.n, float(grid.radius), kind, *_geometry_key(geometry, material))
        with _CACHE_LOCK:
            if key in _CACHE:
                _CACHE.move_to_end(key)
                return _CACHE[key]
            kernel = cls._compute(grid, geometry, material, kind)
            _CACHE[key] = kernel
            while len(_CACHE) > _CACHE_SIZE:
                _CACHE.popitem(last=False)
            return kernel

    @classmethod
    def _compute(cls, grid: CupGrid, geometry: Geometry, material: Material, kind: str) -> ElasticKernel:
        n = grid.n
        n_deg = cell_kernel_degrees(grid)
        full = cap_cell_kernel(grid, combined_compliance(n_deg, geometry, material, kind))
        even = bool(np.array_equal(full, full[::-1, :]) and np.array_equal(full, full[:, ::-1]))
        if even:
            # the offsets +-(n - 1) share one slot of a period 2n - 2 and their kernel values are
            # equal, so the circular convolution is still the linear one: 2n - 2 = 2^(k+1) on the
            # 2^k + 1 grids, a power of two instead of next_fast_len(2n - 1) (135 at 65 nodes)
            size = 2 * n - 2
        else:  # pragma: no cover - the cap-cell kernels are even by construction
            size = scipy.fft.next_fast_len(2 * n - 1, real=True)
        wrapped = np.zeros((size, size))
        idx = np.arange(-(n - 1), n) % size
        wrapped[np.ix_(idx, idx)] = full
        kernel_q = scipy.fft.rfft2(wrapped)
        if even:  # the transform of a real even sequence is real: a real-by-complex product
            kernel_q = np.ascontiguousarray(kernel_q.real)
        kernel_q.setflags(write=False)
        return cls(n, kind, full, n_deg, (size, size), kernel_q)

    def deformation(self, pressure: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """Radial deformation delta_ij = sum_kl D_{i-k, j-l} p_kl (m), model.md 6.1.

        Linear (non-periodic) convolution by a zero-padded real FFT with the kernel's transform
        precomputed.  The 2-D transforms are done one axis at a time and pruned: the forward
        row transforms run over the n pressure rows only (the padding rows are zero), the
        inverse row transforms over the n rows that are kept.  Same result as the full
        ``rfft2``/``irfft2`` pair to rounding (5e-16 relative), 1.5-1.8x faster per call at
        65-513 nodes (idle machine).

        Parameters
        ----------
        pressure : ndarray (n, n)
            Pressure at the grid nodes (Pa).
        out : ndarray (n, n), optional
            Written in place and returned when given.

        Returns
        -------
        ndarray (n, n), m; > 0 opens the gap.
        """
        p = np.asarray(pressure, dtype=float)
        if p.shape != (self.n, self.n):
            raise InvalidParameterError(f"pressure must have shape {(self.n, self.n)}, got {p.shape}")
        n = self.n
        if n >= _SPLIT_FFT_FROM:
            return self._deformation_in_halves(p, out)
        rows, cols = self.fft_shape
        if _direct_fft_works():
            full = _direct_convolution(p, self._kernel_q, cols)
        else:
            p_q = scipy.fft.fft(scipy.fft.rfft(p, n=cols, axis=1), n=rows, axis=0, overwrite_x=True)
            p_q *= self._kernel_q
            half = scipy.fft.ifft(p_q, axis=0, overwrite_x=True)[:n]
            full = scipy.fft.irfft(half, n=cols, axis=1)
        if out is None:
            return np.array(full[:, :n])
        out[...] = full[:, :n]
        return out

    def _deformation_in_halves(self, p: FloatArray, out: FloatArray | None) -> FloatArray:
        """Return :meth:`deformation` with each axis pass split into two halves on the two cores.

        The halves (rows, then columns, then rows) run by :func:`hipwear._parallel.run_pair`; the
        same bits as the unsplit transforms (each 1-D transform is computed alike).
        """
        n = self.n
        rows, cols = self.fft_shape
        m = self._kernel_q.shape[1]
        spectrum = np.empty((n, m), dtype=complex)
        kept = np.empty((n, m), dtype=complex)
        result = np.empty((n, n)) if out is None else out

        def forward_rows(a: int, b: int) -> None:
            spectrum[a:b] = scipy.fft.rfft(p[a:b], n=cols, axis=1)

        def columns(a: int, b: int) -> None:
            q = scipy.fft.fft(spectrum[:, a:b], n=rows, axis=0)
            q *= self._kernel_q[:, a:b]
            kept[:, a:b] = scipy.fft.ifft(q, axis=0, overwrite_x=True)[:n]

        def inverse_rows(a: int, b: int) -> None:
            result[a:b] = scipy.fft.irfft(kept[a:b], n=cols, axis=1)[:, :n]

        h = n // 2
        run_pair(forward_rows, (0, h), (h, n))
        run_pair(columns, (0, m // 2), (m // 2, m))
        run_pair(inverse_rows, (0, h), (h, n))
        return result
