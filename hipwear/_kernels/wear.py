"""Bilinear sampling of cup-grid and head-grid fields at rotated directions (model.md 2 and 7.2).

Legend: ``f`` the field sampled, shape (n_theta, n_phi); ``q`` a (3, 3) rotation applied to the
directions ``r`` (3, a, b) before sampling, so each output node reads ``f`` at ``d = q r``;
``th, ph`` the spherical angles of ``d`` (polar axis z, model.md 1.1), ``th = atan2(|d_xy|, d_z)``
and ``ph = atan2(d_y, d_x)``; ``i, j`` the lower cell corner, ``t, s`` the local coordinates in
[0, 1] along theta and phi.  Bilinear in (theta, phi):

    f(th, ph) = (1-t)[(1-s) f_ij + s f_i,j+1] + t[(1-s) f_i+1,j + s f_i+1,j+1]

Cup grid: phi in [beta, beta + pi], not periodic; a direction with ``(ph - beta) mod 2 pi`` beyond
pi (by more than ``_EDGE`` rad) lies outside the cup (``r . n_cup < 0``, model.md 1.2).  Head
grid: phi_H in [0, 2 pi), periodic (node m wraps to node 0).
"""

from __future__ import annotations

import math

from .._jit import jit, jit_inline

# Directions within this angle (rad) of the rim meridians count as on the rim: rounding in q r
# must not drop a rim node (a rotation by the identity maps a head node exactly onto it).
_EDGE = 1e-9
_TWO_PI = 2.0 * math.pi


@jit_inline
def _rotated(q, r, a, b):
    """Return d = q r[:, a, b] as (x, y, z)."""
    rx = r[0, a, b]
    ry = r[1, a, b]
    rz = r[2, a, b]
    x = q[0, 0] * rx + q[0, 1] * ry + q[0, 2] * rz
    y = q[1, 0] * rx + q[1, 1] * ry + q[1, 2] * rz
    z = q[2, 0] * rx + q[2, 1] * ry + q[2, 2] * rz
    return x, y, z


@jit_inline
def _angles(x, y, z):
    """Return (th, ph) of the direction (x, y, z); ph = atan2(y, x) in (-pi, pi]."""
    return math.atan2(math.hypot(x, y), z), math.atan2(y, x)


@jit
def _rotated_angles(q, r, a, b):
    """Return (th, ph) of d = q r[:, a, b] (:func:`_angles`)."""
    x, y, z = _rotated(q, r, a, b)
    return _angles(x, y, z)


@jit_inline
def _cup_cell(n_t, n_p, phi0, dtheta, dphi, span, th, ph):
    """Return (i, j, t, s) of the angles (th, ph) on an (n_t, n_p) cup grid; i = -1 beyond the rim."""
    ph = ph - phi0
    ph = ph - _TWO_PI * math.floor(ph / _TWO_PI)
    if ph > span:
        if ph >= _TWO_PI - _EDGE:
            ph = 0.0
        elif ph <= span + _EDGE:
            ph = span
        else:
            return -1, 0, 0.0, 0.0
    fi = th / dtheta
    i = min(int(fi), n_t - 2)
    fj = ph / dphi
    j = min(int(fj), n_p - 2)
    return i, j, fi - i, fj - j


@jit_inline
def _head_cell(n_t, m, dtheta, dphi, th, ph):
    """Return (i, j0, j1, t, s) of the angles (th, ph) on an (n_t, m) periodic head grid."""
    if ph < 0.0:
        ph += _TWO_PI
    fi = th / dtheta
    i = min(int(fi), n_t - 2)
    fj = ph / dphi
    j = int(fj)
    return i, j % m, (j + 1) % m, fi - i, fj - j


@jit_inline
def _bilinear(f, i, j0, j1, t, s):
    """Return the bilinear sum of the module docstring on the corners i, i + 1 and j0, j1."""
    return (1.0 - t) * ((1.0 - s) * f[i, j0] + s * f[i, j1]) + t * (
        (1.0 - s) * f[i + 1, j0] + s * f[i + 1, j1]
    )


@jit_inline
def _cup_sample(f, phi0, dtheta, dphi, span, th, ph, outside):
    """Return f at the spherical angles (th, ph), or ``outside`` beyond the rim (bilinear)."""
    i, j, t, s = _cup_cell(f.shape[0], f.shape[1], phi0, dtheta, dphi, span, th, ph)
    if i < 0:
        return outside
    return _bilinear(f, i, j, j + 1, t, s)


@jit
def sample_cup_field(f, phi0, dtheta, dphi, q, r, outside, out):
    """Write ``out[a, b] = f(q r[:, a, b])`` on the cup grid, or ``outside`` beyond the rim.

    Parameters
    ----------
    f : float64 (n_theta, n_phi)
        Cup-grid field (nodes ``theta_i = i dtheta``, ``phi_j = phi0 + j dphi``).
    phi0 : float
        Azimuth of the first phi node, the cup inclination beta (rad).
    dtheta, dphi : float
        Grid spacings (rad).
    q : float64 (3, 3)
        Rotation applied to the directions (head to cup: Q of model.md 1.4).
    r : float64 (3, a, b)
        Unit directions (head-grid r_hat_H).
    outside : float
        Value written where ``q r`` lies outside the cup domain.
    out : float64 (a, b)
        Result, overwritten.
    """
    span = dphi * (f.shape[1] - 1)
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            th, ph = _rotated_angles(q, r, a, b)
            out[a, b] = _cup_sample(f, phi0, dtheta, dphi, span, th, ph, outside)


@jit
def sample_cup_support(f, phi0, dtheta, dphi, q, r, axis, cos_limit, out):
    """Write :func:`sample_cup_field` with ``outside = 0`` for a field that is 0 far from ``axis``.

    ``f`` must be 0 at every cup node whose direction makes an angle above ``alpha`` with the
    unit vector ``axis``, and ``cos_limit = cos(alpha + cell diagonal)``: a direction ``d = q r``
    with ``d . axis < cos_limit`` then has four zero corners, and 0 is written without its
    angles (the same value as the bilinear sum, which is exactly 0 there).
    """
    span = dphi * (f.shape[1] - 1)
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            x, y, z = _rotated(q, r, a, b)
            if x * axis[0] + y * axis[1] + z * axis[2] < cos_limit:
                out[a, b] = 0.0
                continue
            th, ph = _angles(x, y, z)
            out[a, b] = _cup_sample(f, phi0, dtheta, dphi, span, th, ph, 0.0)


@jit
def sample_head_field(f, dtheta, dphi, q, r, out):
    """Write ``out[a, b] = f(q r[:, a, b])`` on the periodic head grid.

    Parameters
    ----------
    f : float64 (n_theta, m)
        Head-grid field (nodes ``theta_i = i dtheta``, ``phi_j = j dphi``, ``m dphi = 2 pi``).
    dtheta, dphi : float
        Grid spacings (rad).
    q : float64 (3, 3)
        Rotation applied to the directions (cup to head: Q^T of model.md 2).
    r : float64 (3, a, b)
        Unit directions (cup-grid r_hat).
    out : float64 (a, b)
        Result, overwritten.
    """
    n_t = f.shape[0]
    m = f.shape[1]
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            th, ph = _rotated_angles(q, r, a, b)
            i, j0, j1, t, s = _head_cell(n_t, m, dtheta, dphi, th, ph)
            out[a, b] = _bilinear(f, i, j0, j1, t, s)


@jit
def cup_sampling_plan(phi0, dtheta, dphi, n_t, n_p, q, r, index, tt, ss):
    """Write the plan of :func:`sample_cup_field` (outside 0) for an (n_t, n_p) cup field.

    For each direction k (``r`` flattened in C order): ``index[k]`` the flat lower corner
    ``i n_p + j`` (-1 outside the cup), ``tt[k], ss[k]`` the local coordinates (the sampler's
    :func:`_cup_cell`), so :func:`apply_cup_plan` gives its values.
    """
    span = dphi * (n_p - 1)
    cols = r.shape[2]
    for a in range(r.shape[1]):
        for b in range(cols):
            k = a * cols + b
            th, ph = _rotated_angles(q, r, a, b)
            i, j, t, s = _cup_cell(n_t, n_p, phi0, dtheta, dphi, span, th, ph)
            index[k] = -1 if i < 0 else i * n_p + j
            tt[k] = t
            ss[k] = s


@jit
def apply_cup_plan(f, index, tt, ss, out):
    """Write the bilinear samples of the cup field ``f`` by a :func:`cup_sampling_plan` into ``out``."""
    n_p = f.shape[1]
    cols = out.shape[1]
    for k in range(index.size):
        a = k // cols
        b = k - a * cols
        c = index[k]
        if c < 0:
            out[a, b] = 0.0
            continue
        i = c // n_p
        j = c - i * n_p
        out[a, b] = _bilinear(f, i, j, j + 1, tt[k], ss[k])


@jit
def head_sampling_plan(dtheta, dphi, n_t, m, q, r, lower, upper, tt, ss):
    """Write the plan of :func:`sample_head_field` for an (n_t, m) periodic head field.

    ``lower[k], upper[k]``: the flat corners ``i m + j0`` and ``i m + j1`` of direction k (the
    second theta row is one row on); ``tt, ss`` the local coordinates (the sampler's
    :func:`_head_cell`).
    """
    cols = r.shape[2]
    for a in range(r.shape[1]):
        for b in range(cols):
            k = a * cols + b
            th, ph = _rotated_angles(q, r, a, b)
            i, j0, j1, t, s = _head_cell(n_t, m, dtheta, dphi, th, ph)
            lower[k] = i * m + j0
            upper[k] = i * m + j1
            tt[k] = t
            ss[k] = s


@jit
def apply_head_plan(f, lower, upper, tt, ss, out):
    """Write the bilinear samples of the head field ``f`` by a :func:`head_sampling_plan` into ``out``."""
    m = f.shape[1]
    cols = out.shape[1]
    for k in range(lower.size):
        a = k // cols
        b = k - a * cols
        i = lower[k] // m
        out[a, b] = _bilinear(f, i, lower[k] - i * m, upper[k] - i * m, tt[k], ss[k])
