"""Projected Gauss-Seidel relaxation of the EHL system for the FAS multigrid (model.md 11 item 1).

Legend as in :mod:`hipwear._kernels.reynolds` (``P``, ``H``, ``Ho``, ``sc``, ``sf``, ``ft``, ``gp``,
``dth``, ``dph``, ``kw``, ``ks``, ``so``), plus ``f`` the FAS right-hand side of the Reynolds rows
(0 on the finest grid), ``Kw`` the (2w+1, 2w+1) window of the dimensionless elastic kernel around
its centre (``Kw[w, w]`` = D00), ``h0`` the dimensionless floor film, ``floor`` whether the floor
is on.

One node update (``_relax_node``): the Reynolds residual r - f and its derivative A with respect
to P_ij *including the elastic film change* K P_ij of every film the node's stencil reads (the
semi-system of Hu & Zhu 2000, by a one-sided difference of the exact residual), then

* a cavitated node (P = 0, r - f <= 0) stays;
* the full Newton update -(r - f)/A would pull the film below the floor: the floor update
  (h0 - H)/D00 (the node becomes a boundary-film node, model.md section 2);
* else the under-relaxed update -omega (r - f)/A, with omega = omega_lo + (1 - omega_lo) q^2 and
  q = min(1, Poiseuille diagonal / |A|): full Gauss-Seidel where the Poiseuille term dominates,
  omega_lo where the wedge-elastic term does (point Gauss-Seidel is unstable there, model.md 11);
* P >= 0 projected.

After each change the films of the (2w+1)^2 window are updated with the kernel; the caller
recomputes the whole film by FFT after a sweep.
"""

from __future__ import annotations

from .._jit import jit, jit_inline
from .reynolds import _face_mobilities, _limited, _phi_face, _theta_face


@jit
def node_residual(P, H, Ho, sc, sf, ft, gp, dth, dph, kw, ks, so, i, j):
    """Return the Reynolds residual r = L - C - S at interior node (i, j) (as ``residual``)."""
    xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
    return _node_residual(P, H, Ho, sc, sf, ft, gp, dth, dph, kw, ks, so, i, j, xe, xw, zn, zs)


@jit_inline
def _node_residual(P, H, Ho, sc, sf, ft, gp, dth, dph, kw, ks, so, i, j, xe, xw, zn, zs):
    """:func:`node_residual` with the node's Poiseuille face coefficients given."""
    n0, n1 = P.shape
    s = sc[i]
    lap = s * (xe * (P[i + 1, j] - P[i, j]) - xw * (P[i, j] - P[i - 1, j])) / (dth * dth)
    lap += (zn * (P[i, j + 1] - P[i, j]) - zs * (P[i, j] - P[i, j - 1])) / (dph * dph)
    fe = _theta_face(H, i, j, ft[i, j], so, n0)
    fw = _theta_face(H, i - 1, j, ft[i - 1, j], so, n0)
    gn = _phi_face(H, i, j, gp[i, j], so, n1)
    gs = _phi_face(H, i, j - 1, gp[i, j - 1], so, n1)
    wedge = kw * s * ((fe - fw) / dth + (gn - gs) / dph)
    return lap - wedge - ks * s * s * (H[i, j] - Ho[i, j])


@jit_inline
def _kw(Kw, w, di, dj):
    """Kernel window entry at offset (di, dj), 0 outside the window."""
    if -w <= di <= w and -w <= dj <= w:
        return Kw[di + w, dj + w]
    return 0.0


@jit_inline
def _theta_face_k(H, i, j, u, so, n0, Kw, w, ic, jc):
    """d(u H_face)/dP_(ic, jc) of the theta face (i, i+1) at column j through the films it reads."""
    if u >= 0.0:
        if so and i - 1 >= 0:
            _, wu, wuu, wd = _limited(H[i, j], H[i - 1, j], H[i + 1, j], so)
            return u * (
                wu * _kw(Kw, w, i - ic, j - jc)
                + wuu * _kw(Kw, w, i - 1 - ic, j - jc)
                + wd * _kw(Kw, w, i + 1 - ic, j - jc)
            )
        return u * _kw(Kw, w, i - ic, j - jc)
    if so and i + 2 <= n0 - 1:
        _, wu, wuu, wd = _limited(H[i + 1, j], H[i + 2, j], H[i, j], so)
        return u * (
            wu * _kw(Kw, w, i + 1 - ic, j - jc)
            + wuu * _kw(Kw, w, i + 2 - ic, j - jc)
            + wd * _kw(Kw, w, i - ic, j - jc)
        )
    return u * _kw(Kw, w, i + 1 - ic, j - jc)


@jit_inline
def _phi_face_k(H, i, j, u, so, n1, Kw, w, ic, jc):
    """d(u H_face)/dP_(ic, jc) of the phi face (j, j+1) at row i through the films it reads."""
    if u >= 0.0:
        if so and j - 1 >= 0:
            _, wu, wuu, wd = _limited(H[i, j], H[i, j - 1], H[i, j + 1], so)
            return u * (
                wu * _kw(Kw, w, i - ic, j - jc)
                + wuu * _kw(Kw, w, i - ic, j - 1 - jc)
                + wd * _kw(Kw, w, i - ic, j + 1 - jc)
            )
        return u * _kw(Kw, w, i - ic, j - jc)
    if so and j + 2 <= n1 - 1:
        _, wu, wuu, wd = _limited(H[i, j + 1], H[i, j + 2], H[i, j], so)
        return u * (
            wu * _kw(Kw, w, i - ic, j + 1 - jc)
            + wuu * _kw(Kw, w, i - ic, j + 2 - jc)
            + wd * _kw(Kw, w, i - ic, j - jc)
        )
    return u * _kw(Kw, w, i - ic, j + 1 - jc)


@jit
def semi_diagonal(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, i, j):
    """Return (dr_ij/dP_ij including the elastic film change of every film r_ij reads, Poiseuille part).

    dr/dP_ij at fixed films plus sum_kl dr_ij/dH_kl K_(k-i, l-j) (the terms of
    ``jacobian_triplets``, contracted with the kernel window).
    """
    xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
    return _semi_diagonal(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, i, j, xe, xw, zn, zs)


@jit_inline
def _semi_diagonal(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, i, j, xe, xw, zn, zs):
    """:func:`semi_diagonal` with the node's Poiseuille face coefficients given."""
    n0, n1 = P.shape
    idt2 = 1.0 / (dth * dth)
    idp2 = 1.0 / (dph * dph)
    s = sc[i]
    h = H[i, j]
    dh3 = 3.0 * h * h
    pois = s * (xe + xw) * idt2 + (zn + zs) * idp2
    de = P[i + 1, j] - P[i, j]
    dw = P[i, j] - P[i - 1, j]
    dn = P[i, j + 1] - P[i, j]
    ds = P[i, j] - P[i, j - 1]
    k00 = Kw[w, w]
    k_t = _kw(Kw, w, 1, 0)  # the window is symmetric: offsets +-1 in theta alike, +-1 in phi alike
    k_p = _kw(Kw, w, 0, 1)
    dh = (
        s * (sf[i] * 0.5 * dh3 * de - sf[i - 1] * 0.5 * dh3 * dw) * idt2
        + (0.5 * dh3 * dn - 0.5 * dh3 * ds) * idp2
        - ks * s * s
    ) * k00
    dh += s * sf[i] * 1.5 * H[i + 1, j] ** 2 * de * idt2 * k_t
    dh -= s * sf[i - 1] * 1.5 * H[i - 1, j] ** 2 * dw * idt2 * k_t
    dh += 1.5 * H[i, j + 1] ** 2 * dn * idp2 * k_p
    dh -= 1.5 * H[i, j - 1] ** 2 * ds * idp2 * k_p
    ct = -kw * s / dth
    cp = -kw * s / dph
    if so == 0:
        # first-order upwind faces: each face reads its upwind node's film only
        ue = ft[i, j]
        uw = ft[i - 1, j]
        un = gp[i, j]
        us = gp[i, j - 1]
        dh += ct * (ue * (k00 if ue >= 0.0 else k_t) - uw * (k_t if uw >= 0.0 else k00))
        dh += cp * (un * (k00 if un >= 0.0 else k_p) - us * (k_p if us >= 0.0 else k00))
        return -pois + dh, pois
    dh += ct * (
        _theta_face_k(H, i, j, ft[i, j], so, n0, Kw, w, i, j)
        - _theta_face_k(H, i - 1, j, ft[i - 1, j], so, n0, Kw, w, i, j)
    )
    dh += cp * (
        _phi_face_k(H, i, j, gp[i, j], so, n1, Kw, w, i, j)
        - _phi_face_k(H, i, j - 1, gp[i, j - 1], so, n1, Kw, w, i, j)
    )
    return -pois + dh, pois


@jit_inline
def _apply_local(H, Kw, w, i, j, d):
    """Add the film change of a pressure change ``d`` at (i, j) to the films of the window."""
    n0, n1 = H.shape
    for a in range(-w, w + 1):
        ii = i + a
        if ii < 0 or ii >= n0:
            continue
        for b in range(-w, w + 1):
            jj = j + b
            if 0 <= jj < n1:
                H[ii, jj] += Kw[a + w, b + w] * d


@jit_inline
def _relax_node(
    P, H, Ho, f, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, h0, floor, omega_lo, adaptive, i, j
):
    """Relax node (i, j) in place (see the module docstring); return |change of P|."""
    xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
    r0 = _node_residual(P, H, Ho, sc, sf, ft, gp, dth, dph, kw, ks, so, i, j, xe, xw, zn, zs) - f[i, j]
    if P[i, j] <= 0.0 and r0 <= 0.0:
        return 0.0
    a, pois = _semi_diagonal(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, i, j, xe, xw, zn, zs)
    if not a < 0.0:
        return 0.0  # not a descent direction here (never seen in the hip regime): leave the node
    om = omega_lo
    if adaptive:
        q = min(1.0, pois / (-a))
        om = omega_lo + (1.0 - omega_lo) * q * q
    d = -om * r0 / a
    k00 = Kw[w, w]
    if floor and H[i, j] - k00 * r0 / a < h0:
        d = (h0 - H[i, j]) / k00
    if P[i, j] + d < 0.0:
        d = -P[i, j]
    P[i, j] += d
    _apply_local(H, Kw, w, i, j, d)
    return abs(d)


@jit
def relax_sweep(
    P, H, Ho, f, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, h0, floor, omega_lo, forward, j0, j1
):
    """One lexicographic Gauss-Seidel sweep over the columns j0 <= j < j1; adaptive omega.

    Theta index up (``forward``) or down, all interior rows.  Two column blocks at least
    2 max(w, 2) apart touch no common node (P is read within +-1, H within +-2, H written within
    +-w), so they may run at once (:mod:`hipwear._parallel`).
    """
    n0 = P.shape[0]
    for ii in range(1, n0 - 1):
        i = ii if forward else n0 - 1 - ii
        for j in range(j0, j1):
            _relax_node(
                P, H, Ho, f, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, h0, floor, omega_lo, True, i, j
            )


@jit
def relax_nodes(P, H, Ho, f, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, h0, floor, omega, nodes, sweeps):
    """Gauss-Seidel sweeps (alternating order) over the flat node list ``nodes``, fixed omega."""
    n1 = P.shape[1]
    for s in range(sweeps):
        for q in range(nodes.size):
            k = nodes[q] if s % 2 == 0 else nodes[nodes.size - 1 - q]
            i = k // n1
            j = k - i * n1
            _relax_node(
                P, H, Ho, f, sc, sf, ft, gp, dth, dph, kw, ks, so, Kw, w, h0, floor, omega, False, i, j
            )
