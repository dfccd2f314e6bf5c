"""Finite-difference Reynolds operator on the cup grid (model.md 3.3), residual and Jacobian parts.

Legend (dimensionless, model.md section 5): ``P`` pressure, ``H`` film, ``Ho`` film of the
previous time level, ``sc`` sin(theta_i) (n,), ``sf`` sin(theta_{i+1/2}) (n-1,), ``ft`` the
theta-face velocity sin(theta_{i+1/2}) u_theta(theta_{i+1/2}, phi_j) (n-1, n), ``gp`` the phi-face
velocity u_phi(theta_i, phi_{j+1/2}) (n, n-1), ``dth``/``dph`` spacings, ``kw`` wedge factor
(6 times a continuation factor), ``ks`` squeeze factor 12/DT (0 for steady), ``so`` the upwind order
of the wedge faces: 0 first order, 1 second order (1.5 H_up - 0.5 H_upup), 2 second order with a
minmod limiter (see ``_limited``); first order at the first interior node in every case.

Residual ``r = L - C - S`` (model.md 3.3); boundary rows are 0.  The Jacobian is returned as
coordinate triplets of dr/dP (5-point) and dr/dH (up to 9 nodes: the Poiseuille faces and the
upwind wedge faces) for a list of rows.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, jit_inline


@jit_inline
def _face_mobilities(H, sf, i, j):
    """Return the Poiseuille face coefficients (xe, xw, zn, zs) at interior node (i, j).

    Face-averaged h^3 (model.md 3.3): theta faces i +- 1/2 weighted by sin(theta) there (``sf``),
    phi faces j +- 1/2 unweighted.
    """
    h3 = H[i, j] ** 3
    xe = sf[i] * 0.5 * (h3 + H[i + 1, j] ** 3)
    xw = sf[i - 1] * 0.5 * (h3 + H[i - 1, j] ** 3)
    zn = 0.5 * (h3 + H[i, j + 1] ** 3)
    zs = 0.5 * (h3 + H[i, j - 1] ** 3)
    return xe, xw, zn, zs


@jit
def residual(P, H, Ho, sc, sf, ft, gp, dth, dph, kw, ks, so, out):
    """Write the Reynolds residual r = L - C - S at interior nodes into ``out`` (boundary 0)."""
    n0, n1 = P.shape
    idt2 = 1.0 / (dth * dth)
    idp2 = 1.0 / (dph * dph)
    for i in range(n0):
        out[i, 0] = 0.0
        out[i, n1 - 1] = 0.0
    for j in range(n1):
        out[0, j] = 0.0
        out[n0 - 1, j] = 0.0
    for i in range(1, n0 - 1):
        s = sc[i]
        for j in range(1, n1 - 1):
            xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
            lap = s * (xe * (P[i + 1, j] - P[i, j]) - xw * (P[i, j] - P[i - 1, j])) * idt2
            lap += (zn * (P[i, j + 1] - P[i, j]) - zs * (P[i, j] - P[i, j - 1])) * idp2
            # theta faces i+1/2 (east) and i-1/2 (west)
            fe = _theta_face(H, i, j, ft[i, j], so, n0)
            fw = _theta_face(H, i - 1, j, ft[i - 1, j], so, n0)
            gn = _phi_face(H, i, j, gp[i, j], so, n1)
            gs = _phi_face(H, i, j - 1, gp[i, j - 1], so, n1)
            wedge = kw * s * ((fe - fw) / dth + (gn - gs) / dph)
            sq = ks * s * s * (H[i, j] - Ho[i, j])
            out[i, j] = lap - wedge - sq


@jit_inline
def _limited(hu, huu, hd, so):
    """Return (face value, d/dH_up, d/dH_upup, d/dH_down) of a second-order upwind face.

    ``so == 1``: the unlimited 1.5 H_up - 0.5 H_upup of Venner & Lubrecht (model.md 3.3).
    ``so == 2``: minmod-limited, H_face = H_up + 0.5 minmod(H_up - H_upup, H_down - H_up):
    second order where H is smooth and monotone, first order at an extremum, never outside the
    neighbouring node values (no negative faces in the unresolved EHL inlet, where the unlimited
    extrapolation overshoots).
    """
    if so == 1:
        return 1.5 * hu - 0.5 * huu, 1.5, -0.5, 0.0
    a = hu - huu
    b = hd - hu
    if a * b <= 0.0:
        return hu, 1.0, 0.0, 0.0
    if abs(a) <= abs(b):
        return hu + 0.5 * a, 1.5, -0.5, 0.0
    return hu + 0.5 * b, 0.5, 0.0, 0.5


@jit_inline
def _theta_face(H, i, j, u, so, n0):
    """Flux u * H_face at the theta face between nodes i and i+1."""
    if u >= 0.0:
        if so and i - 1 >= 0:
            return u * _limited(H[i, j], H[i - 1, j], H[i + 1, j], so)[0]
        return u * H[i, j]
    if so and i + 2 <= n0 - 1:
        return u * _limited(H[i + 1, j], H[i + 2, j], H[i, j], so)[0]
    return u * H[i + 1, j]


@jit_inline
def _phi_face(H, i, j, u, so, n1):
    """Flux u * H_face at the phi face between nodes j and j+1."""
    if u >= 0.0:
        if so and j - 1 >= 0:
            return u * _limited(H[i, j], H[i, j - 1], H[i, j + 1], so)[0]
        return u * H[i, j]
    if so and j + 2 <= n1 - 1:
        return u * _limited(H[i, j + 1], H[i, j + 2], H[i, j], so)[0]
    return u * H[i, j + 1]


@jit_inline
def _put3(rows, cols, vals, k, r, c_up, c_uu, c_dn, w_up, w_uu, w_dn, scale):
    """Append the (up, upup, down) derivative triplets, skipping zero weights; return new k.

    Without branches: all three slots from k are written and k moves past the entries of
    non-zero weight only (a skipped entry's slot is written again by the next one), so up to two
    slots after the returned k hold scratch.  A face has at most two non-zero weights, so a row's
    scratch ends within its 13 slots or the slot after them (:func:`triplet_capacity`).  The
    branches on the weights cost more than the face arithmetic (the minmod limiter's weights
    change from node to node): :func:`jacobian_triplets` for 12096 rows at 129 nodes, one thread,
    1.2 ms against 3.0 ms with them (session 38).
    """
    rows[k] = r
    cols[k] = c_up
    vals[k] = scale * w_up
    k += 1
    rows[k] = r
    cols[k] = c_uu
    vals[k] = scale * w_uu
    k += w_uu != 0.0
    rows[k] = r
    cols[k] = c_dn
    vals[k] = scale * w_dn
    k += w_dn != 0.0
    return k


@jit_inline
def _add_theta_face(rows, cols, vals, k, r, H, i, j, u, coef, so, n0, n1):
    """Append d(coef * u * H_face)/dH of the theta face (i, i+1) to the triplets; return new k."""
    if u >= 0.0:
        if so and i - 1 >= 0:
            _, wu, wuu, wd = _limited(H[i, j], H[i - 1, j], H[i + 1, j], so)
            return _put3(
                rows, cols, vals, k, r, i * n1 + j, (i - 1) * n1 + j, (i + 1) * n1 + j, wu, wuu, wd, coef * u
            )
        return _put3(rows, cols, vals, k, r, i * n1 + j, 0, 0, 1.0, 0.0, 0.0, coef * u)
    if so and i + 2 <= n0 - 1:
        _, wu, wuu, wd = _limited(H[i + 1, j], H[i + 2, j], H[i, j], so)
        return _put3(
            rows, cols, vals, k, r, (i + 1) * n1 + j, (i + 2) * n1 + j, i * n1 + j, wu, wuu, wd, coef * u
        )
    return _put3(rows, cols, vals, k, r, (i + 1) * n1 + j, 0, 0, 1.0, 0.0, 0.0, coef * u)


@jit_inline
def _add_phi_face(rows, cols, vals, k, r, H, i, j, u, coef, so, n1):
    """Append d(coef * u * H_face)/dH of the phi face (j, j+1) to the triplets; return new k."""
    if u >= 0.0:
        if so and j - 1 >= 0:
            _, wu, wuu, wd = _limited(H[i, j], H[i, j - 1], H[i, j + 1], so)
            return _put3(
                rows, cols, vals, k, r, i * n1 + j, i * n1 + j - 1, i * n1 + j + 1, wu, wuu, wd, coef * u
            )
        return _put3(rows, cols, vals, k, r, i * n1 + j, 0, 0, 1.0, 0.0, 0.0, coef * u)
    if so and j + 2 <= n1 - 1:
        _, wu, wuu, wd = _limited(H[i, j + 1], H[i, j + 2], H[i, j], so)
        return _put3(
            rows, cols, vals, k, r, i * n1 + j + 1, i * n1 + j + 2, i * n1 + j, wu, wuu, wd, coef * u
        )
    return _put3(rows, cols, vals, k, r, i * n1 + j + 1, 0, 0, 1.0, 0.0, 0.0, coef * u)


@jit_inline
def _row_triplets(
    P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, f, r, pr, pc, pv, kp, hr, hc, hv, kh, idt2, idp2
):
    """Write row ``r`` (interior node of flat index ``f``) of dr/dP and dr/dH from slots kp, kh.

    Five dr/dP entries, then up to 13 dr/dH entries (the Poiseuille faces, then the upwind wedge
    faces, zero weights skipped); returns the next free slots (kp, kh).  The one place the
    Jacobian's entries are computed: :func:`jacobian_triplets` and :func:`jacobian_reduced_rows`
    (``idt2``, ``idp2``: 1/dth^2 and 1/dph^2, computed once by the caller).
    """
    n0, n1 = P.shape
    i = f // n1
    j = f - i * n1
    s = sc[i]
    h = H[i, j]
    dh3 = 3.0 * h * h
    xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
    # dr/dP (Poiseuille, linear in P)
    pr[kp] = r
    pc[kp] = f
    pv[kp] = -s * (xe + xw) * idt2 - (zn + zs) * idp2
    pr[kp + 1] = r
    pc[kp + 1] = f + n1
    pv[kp + 1] = s * xe * idt2
    pr[kp + 2] = r
    pc[kp + 2] = f - n1
    pv[kp + 2] = s * xw * idt2
    pr[kp + 3] = r
    pc[kp + 3] = f + 1
    pv[kp + 3] = zn * idp2
    pr[kp + 4] = r
    pc[kp + 4] = f - 1
    pv[kp + 4] = zs * idp2
    kp += 5
    # dr/dH of the Poiseuille faces
    de = P[i + 1, j] - P[i, j]
    dw = P[i, j] - P[i - 1, j]
    dn = P[i, j + 1] - P[i, j]
    ds = P[i, j] - P[i, j - 1]
    hr[kh] = r
    hc[kh] = f
    hv[kh] = (
        s * (sf[i] * 0.5 * dh3 * de - sf[i - 1] * 0.5 * dh3 * dw) * idt2
        + (0.5 * dh3 * dn - 0.5 * dh3 * ds) * idp2
        - ks * s * s
    )
    hr[kh + 1] = r
    hc[kh + 1] = f + n1
    hv[kh + 1] = s * sf[i] * 1.5 * H[i + 1, j] ** 2 * de * idt2
    hr[kh + 2] = r
    hc[kh + 2] = f - n1
    hv[kh + 2] = -s * sf[i - 1] * 1.5 * H[i - 1, j] ** 2 * dw * idt2
    hr[kh + 3] = r
    hc[kh + 3] = f + 1
    hv[kh + 3] = 1.5 * H[i, j + 1] ** 2 * dn * idp2
    hr[kh + 4] = r
    hc[kh + 4] = f - 1
    hv[kh + 4] = -1.5 * H[i, j - 1] ** 2 * ds * idp2
    kh += 5
    # dr/dH of the wedge: r contains -kw s [(fe - fw)/dth + (gn - gs)/dph]
    ct = -kw * s / dth
    cp = -kw * s / dph
    kh = _add_theta_face(hr, hc, hv, kh, r, H, i, j, ft[i, j], ct, so, n0, n1)
    kh = _add_theta_face(hr, hc, hv, kh, r, H, i - 1, j, ft[i - 1, j], -ct, so, n0, n1)
    kh = _add_phi_face(hr, hc, hv, kh, r, H, i, j, gp[i, j], cp, so, n1)
    kh = _add_phi_face(hr, hc, hv, kh, r, H, i, j - 1, gp[i, j - 1], -cp, so, n1)
    return kp, kh


@jit
def jacobian_triplets(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, nodes, pr, pc, pv, hr, hc, hv):
    """Fill the triplets of dr/dP and dr/dH for the interior rows ``nodes`` (flat indices).

    ``pr, pc, pv`` need room for 5 entries per row, ``hr, hc, hv`` for 13; unused slots get
    row -1.  Row numbers in the triplets are positions in ``nodes``; columns are flat node indices.
    """
    idt2 = 1.0 / (dth * dth)
    idp2 = 1.0 / (dph * dph)
    for q in range(pr.size):
        pr[q] = -1
    for q in range(hr.size):
        hr[q] = -1
    kp = 0
    kh = 0
    for r in range(nodes.size):
        f = nodes[r]
        kp, kh = _row_triplets(
            P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, f, r, pr, pc, pv, kp, hr, hc, hv, kh, idt2, idp2
        )
    for q in range(kh, min(kh + 2, hr.size)):  # the last face's scratch (_put3)
        hr[q] = -1


@jit
def jacobian_reduced_rows(
    P,
    H,
    sc,
    sf,
    ft,
    gp,
    dth,
    dph,
    kw,
    ks,
    so,
    nodes,
    offset,
    to_red,
    positions,
    rows_red,
    cols_red,
    vals,
    counts,
    h_col,
    h_val,
):
    """Write the Newton linearisation's Jacobian parts for the rows ``nodes`` in one pass; return (kp, kh).

    The entries of :func:`jacobian_triplets` (the same values in the same order), without the
    triplet arrays: dr/dP entry (row position r, column c) as (``positions[offset + r]``,
    ``to_red[c]``) from slot 0, left out where ``to_red[c] < 0``; dr/dH's entries packed into
    ``h_col``, ``h_val`` from slot 0 (as :func:`pack_film_triplets` packs the triplets), with
    ``counts[offset + r + 1]`` set to row r's count.  ``rows_red``/``cols_red``/``vals`` need room
    for 5 entries per row, ``h_col``/``h_val`` for 13.  Measured (one thread, 12096 rows at 129
    nodes, session 38): 3.3 ms for :meth:`hipwear.reynolds.ReynoldsOperator.jacobian_reduced`
    against 11.0 ms for the triplets, their reduction and packing (the new triplets' face writes
    included, :func:`_put3`); 65 nodes 0.47 against 1.07 ms.
    """
    spr = np.empty(5, np.int64)
    spc = np.empty(5, np.int64)
    spv = np.empty(5, np.float64)
    shr = np.empty(14, np.int64)  # a row's 13 entries and the last face's scratch (_put3)
    shc = np.empty(14, np.int64)
    shv = np.empty(14, np.float64)
    idt2 = 1.0 / (dth * dth)
    idp2 = 1.0 / (dph * dph)
    kp = 0
    kh = 0
    for r in range(nodes.size):
        f = nodes[r]
        _, nh = _row_triplets(
            P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, f, r, spr, spc, spv, 0, shr, shc, shv, 0, idt2, idp2
        )
        row = positions[offset + r]
        for e in range(5):
            c = to_red[spc[e]]
            if c >= 0:
                rows_red[kp] = row
                cols_red[kp] = c
                vals[kp] = spv[e]
                kp += 1
        counts[offset + r + 1] = nh
        for e in range(nh):
            h_col[kh] = shc[e]
            h_val[kh] = shv[e]
            kh += 1
    return kp, kh


@jit
def move_down(a, dst, src, count):
    """Copy ``a[src:src + count]`` to ``a[dst:dst + count]`` (``dst <= src``: front to back is safe)."""
    for q in range(count):
        a[dst + q] = a[src + q]


@jit_inline
def _theta_face_self(H, i, j, u, so, n0, c):
    """d(u * H_face)/dH[c, j] of the theta face (i, i+1), for c = i or i + 1."""
    if u >= 0.0:
        if so and i - 1 >= 0:
            _, wu, _, wd = _limited(H[i, j], H[i - 1, j], H[i + 1, j], so)
            return wu if c == i else wd
        return 1.0 if c == i else 0.0
    if so and i + 2 <= n0 - 1:
        _, wu, _, wd = _limited(H[i + 1, j], H[i + 2, j], H[i, j], so)
        return wu if c == i + 1 else wd
    return 1.0 if c == i + 1 else 0.0


@jit_inline
def _phi_face_self(H, i, j, u, so, n1, c):
    """d(u * H_face)/dH[i, c] of the phi face (j, j+1) over u, for c = j or j + 1."""
    if u >= 0.0:
        if so and j - 1 >= 0:
            _, wu, _, wd = _limited(H[i, j], H[i, j - 1], H[i, j + 1], so)
            return wu if c == j else wd
        return 1.0 if c == j else 0.0
    if so and j + 2 <= n1 - 1:
        _, wu, _, wd = _limited(H[i, j + 1], H[i, j + 2], H[i, j], so)
        return wu if c == j + 1 else wd
    return 1.0 if c == j + 1 else 0.0


@jit
def jacobian_diagonal(P, H, sc, sf, ft, gp, dth, dph, kw, ks, so, nodes, d00, out):
    """Write dr_ii/dP_ii + d00 dr_ii/dH_ii for the interior rows ``nodes`` (flat indices) into ``out``.

    The diagonal of :func:`jacobian_triplets`' dr/dP plus ``d00`` (the dimensionless elastic
    self-compliance) times the diagonal of its dr/dH: the row scaling of the semismooth system,
    without assembling the Jacobian.  ``_theta_face_self`` / ``_phi_face_self`` return the upwind
    face weight of the node itself (the flux is u times that weight, as in the triplets).
    """
    n0, n1 = P.shape
    idt2 = 1.0 / (dth * dth)
    idp2 = 1.0 / (dph * dph)
    for r in range(nodes.size):
        f = nodes[r]
        i = f // n1
        j = f - i * n1
        s = sc[i]
        h = H[i, j]
        dh3 = 3.0 * h * h
        xe, xw, zn, zs = _face_mobilities(H, sf, i, j)
        dp = -s * (xe + xw) * idt2 - (zn + zs) * idp2
        de = P[i + 1, j] - P[i, j]
        dw = P[i, j] - P[i - 1, j]
        dn = P[i, j + 1] - P[i, j]
        ds = P[i, j] - P[i, j - 1]
        dh = (
            s * (sf[i] * 0.5 * dh3 * de - sf[i - 1] * 0.5 * dh3 * dw) * idt2
            + (0.5 * dh3 * dn - 0.5 * dh3 * ds) * idp2
            - ks * s * s
        )
        ct = -kw * s / dth
        cp = -kw * s / dph
        u = ft[i, j]
        dh += (ct * u) * _theta_face_self(H, i, j, u, so, n0, i)
        u = ft[i - 1, j]
        dh += (-ct * u) * _theta_face_self(H, i - 1, j, u, so, n0, i)
        u = gp[i, j]
        dh += (cp * u) * _phi_face_self(H, i, j, u, so, n1, j)
        u = gp[i, j - 1]
        dh += (-cp * u) * _phi_face_self(H, i, j - 1, u, so, n1, j)
        out[r] = dp + dh * d00


def triplet_capacity(n_rows: int) -> tuple[int, int]:
    """Return the triplet array lengths (dr/dP, dr/dH) for ``n_rows`` rows.

    13 dr/dH entries per row at most, and one slot for the last row's scratch (:func:`_put3`).
    """
    return 5 * n_rows, 13 * n_rows + 1


def empty_triplets(n_rows: int) -> tuple[np.ndarray, ...]:
    """Allocate triplet arrays for :func:`jacobian_triplets`."""
    cp, ch = triplet_capacity(n_rows)
    return (
        np.empty(cp, np.int64),
        np.empty(cp, np.int64),
        np.empty(cp, np.float64),
        np.empty(ch, np.int64),
        np.empty(ch, np.int64),
        np.empty(ch, np.float64),
    )


@jit
def complementarity(P, r, H, sigma, nodes, h0, d00, floor, kind, phi):
    """Write the kind and phi = min(P, -sigma r, (H - h0)/d00) of the interior ``nodes``.

    Flat fields ``P``, ``r``, ``H`` (full grid), ``sigma`` per listed node; the last candidate only
    with ``floor``.  ``kind`` is the argmin in that order: 1 (P: cavitated), 0 (r: fluid), 2 (H:
    floor); ties go to the earlier candidate and a NaN candidate wins (np.argmin's rules, so the
    merit sees the NaN).
    """
    for q in range(nodes.size):
        f = nodes[q]
        best = P[f]
        k = 1
        if best == best:
            c = -sigma[q] * r[f]
            if c < best or c != c:
                best = c
                k = 0
            if floor and best == best:
                c = (H[f] - h0) / d00
                if c < best or c != c:
                    best = c
                    k = 2
        kind[q] = k
        phi[q] = best


@jit
def pack_film_triplets(hr, hc, hv, offset, counts, h_col, h_val, k):
    """Append the dr/dH triplets of :func:`jacobian_triplets` (valid ones first, then row -1).

    ``counts[offset + r + 1]`` is raised by one per entry of row r; the columns and values go
    to ``h_col``, ``h_val`` from slot ``k``.  Returns the next free slot.
    """
    for e in range(hr.size):
        r = hr[e]
        if r < 0:
            break
        counts[offset + r + 1] += 1
        h_col[k] = hc[e]
        h_val[k] = hv[e]
        k += 1
    return k
