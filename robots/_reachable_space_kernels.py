"""Compiled (numba) nearest-babbled-pose queries of :class:`robots.reachable_space.ReachableSpace`.

The numpy reference is :func:`robots.reachable_space.reference_distances` (a k-d tree,
``scipy.spatial.cKDTree``, over the same scaled pose features): read that first. The kernels
answer the same question — how far is the nearest babbled pose, up to the radius r — on a
grid of positions with cells of side r / 2 (:class:`robots.reachable_space.ReachableSpace`), so that a
query visits the cells within r of its position (those whose nearest face is farther than
the best distance so far are skipped) and compares the 3 position coordinates before the 6
orientation ones:

* :func:`cell_ids`: the cell of each reference point (the grid the reference is sorted by);
* :func:`nearest_within`: the distance to the nearest reference point of each query (inf
  beyond r);
* :func:`first_within`: the first query (in the given order) with a reference point within r
  — the catch planner's second stage, which checks candidates best first and stops at the
  first reachable one.
* :func:`wrist_violation` (:func:`wrist_angles`: with the angles), :func:`nearest_wrist_within`,
  :func:`first_wrist_within`, :func:`first_wrist_witness` (the point found: its index and wrist angles): the same
  for the wrist-limit reference (rows (w, R₀), ``reference_kind="wrist"``): a reference point
  counts when the spherical wrist's closed-form angles from R₀ to the query's orientation lie
  inside the wrist's limits (numpy references :func:`robots.reachable_space.wrist_violations`
  and :func:`robots.reachable_space.wrist_reference_distances`); with 13 columns (the axial
  reference, ``reference_kind="axial"``) the queries are first turned about the first joint's
  axis by :func:`axial_queries` (numpy reference :func:`robots.reachable_space.axial_rows`) and a
  point counts only where the first joint's turn lies within its limits.

Grid: ``lo`` (3,) the lower corner, ``dims`` (3,) cells per axis, ``cell`` the side (any; r / 2 in use);
``starts`` (n_cells + 1,) the offsets of each cell's points in ``points`` (sorted by cell
id, id = (ix · dims[1] + iy) · dims[2] + iz).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True, fastmath=False)


@njit(**_OPTS)
def cell_ids(P, lo, cell, dims):
    """(n, >= 3) positions -> (n,) int64 cell ids (clipped into the grid)."""
    n = P.shape[0]
    out = np.empty(n, np.int64)
    for i in range(n):
        acc = 0
        for a in range(3):
            c = int(math.floor((P[i, a] - lo[a]) / cell))
            c = min(max(c, 0), dims[a] - 1)
            acc = acc * dims[a] + c
        out[i] = acc
    return out


@njit(**_OPTS)
def _nearest2(u, scale, points, starts, lo, cell, dims, r2, stop_at_first):
    """Squared distance of u (9,) (orientation features × scale) to its nearest reference point if below r2, else inf.

    Visits the cells within ceil(r / cell) of u's own (:func:`_cells_within`), skipping those whose
    nearest face is farther than the best distance so far."""
    best = r2
    found = False
    ids, gaps = _cells_within(u, lo, cell, dims, r2)
    for k in range(ids.shape[0]):
        if gaps[k] > best:
            continue
        cid = ids[k]
        for j in range(starts[cid], starts[cid + 1]):
            d = _position2(u, points, j)
            if d > best:
                continue
            for a in range(3, 9):
                e = u[a] * scale - points[j, a]
                d += e * e
            if d <= best:
                best = d
                found = True
                if stop_at_first:
                    return best
    return best if found else np.inf


@njit(**_OPTS)
def _position2(u, points, j):
    """Squared distance of the first three coordinates of u and of reference row j (the position part)."""
    d = 0.0
    for a in range(3):
        e = u[a] - points[j, a]
        d += e * e
    return d


@njit(**_OPTS)
def _cells_within(u, lo, cell, dims, r2):
    """The grid cells a point within squared distance r2 of u[:3] can lie in, in the walk's order
    (x, then y, then z): their ids (k,) and the squared distance from u to each cell (k,), a lower
    bound of any of its points' (the searches skip a cell whose bound exceeds their best so far)."""
    span = int(math.ceil(math.sqrt(r2) / cell - 1e-9))
    c0 = np.empty(3, np.int64)
    f0 = np.empty(3)  # u's offset inside its own cell
    for a in range(3):
        c0[a] = int(math.floor((u[a] - lo[a]) / cell))
        f0[a] = u[a] - lo[a] - c0[a] * cell
    n = (2 * span + 1) ** 3
    ids, gaps = np.empty(n, np.int64), np.empty(n)
    k = 0
    for dx in range(-span, span + 1):
        ix = c0[0] + dx
        if ix < 0 or ix >= dims[0]:
            continue
        gx = _gap(f0[0], dx, cell)
        for dy in range(-span, span + 1):
            iy = c0[1] + dy
            if iy < 0 or iy >= dims[1]:
                continue
            gxy = gx + _gap(f0[1], dy, cell)
            if gxy > r2:
                continue
            for dz in range(-span, span + 1):
                iz = c0[2] + dz
                if iz < 0 or iz >= dims[2]:
                    continue
                g = gxy + _gap(f0[2], dz, cell)
                if g > r2:
                    continue
                ids[k] = (ix * dims[1] + iy) * dims[2] + iz
                gaps[k] = g
                k += 1
    return ids[:k], gaps[:k]


@njit(**_OPTS)
def _gap(f, d, cell):
    """Squared distance along one axis from a point at offset f inside its cell to the cell d cells away."""
    if d > 0:
        g = d * cell - f
    elif d < 0:
        g = f - (d + 1) * cell
    else:
        return 0.0
    return g * g if g > 0.0 else 0.0


@njit(**_OPTS)
def nearest_within(U, scale, points, starts, lo, cell, dims, r):
    """(m, 9) pose features -> (m,) distance to the nearest reference point (inf beyond r), the
    orientation features multiplied by ``scale`` as the reference's are."""
    m = U.shape[0]
    out = np.empty(m)
    for i in range(m):
        out[i] = math.sqrt(_nearest2(U[i], scale, points, starts, lo, cell, dims, r * r, False))
    return out


@njit(**_OPTS)
def first_within(U, order, scale, points, starts, lo, cell, dims, r):
    """The first index in ``order`` whose row of U (pose features, as :func:`nearest_within`) has a
    reference point within r; −1 if none."""
    for i in order:
        if _nearest2(U[i], scale, points, starts, lo, cell, dims, r * r, True) < np.inf:
            return i
    return -1


# ---------------------------------------------------------------- the wrist-limit reference
@njit(**_OPTS)
def _angle_about(w, u0, u1, u2, v0, v1, v2):
    """The angle θ of the rotation about the unit axis w taking u's projection ⊥ w to v's (Paden–Kahan subproblem 1)."""
    du = u0 * w[0] + u1 * w[1] + u2 * w[2]
    dv = v0 * w[0] + v1 * w[1] + v2 * w[2]
    a0, a1, a2 = u0 - du * w[0], u1 - du * w[1], u2 - du * w[2]
    b0, b1, b2 = v0 - dv * w[0], v1 - dv * w[1], v2 - dv * w[2]
    cr = w[0] * (a1 * b2 - a2 * b1) + w[1] * (a2 * b0 - a0 * b2) + w[2] * (a0 * b1 - a1 * b0)
    return math.atan2(cr, a0 * b0 + a1 * b1 + a2 * b2)


@njit(**_OPTS)
def _unrotate(w, th, x):
    """rot(w, −θ) x (Rodrigues), in place."""
    c, s = math.cos(th), math.sin(th)
    d = (w[0] * x[0] + w[1] * x[1] + w[2] * x[2]) * (1.0 - c)
    y0 = x[0] * c - (w[1] * x[2] - w[2] * x[1]) * s + w[0] * d
    y1 = x[1] * c - (w[2] * x[0] - w[0] * x[2]) * s + w[1] * d
    y2 = x[2] * c - (w[0] * x[1] - w[1] * x[0]) * s + w[2] * d
    x[0], x[1], x[2] = y0, y1, y2


@njit(**_OPTS)
def _turned(th, lo, hi):
    """The angle θ + 2πk (k = −1, 0, 1) nearest [lo, hi] (the first of ties)."""
    best, out = np.inf, th
    for k in (-1.0, 0.0, 1.0):
        x = th + 2.0 * math.pi * k
        v = max(lo - x, x - hi, 0.0)
        if v < best:
            best, out = v, x
    return out


@njit(**_OPTS)
def _outside(th, lo, hi):
    """How far [rad] the angle θ (any turn) lies outside [lo, hi] at its nearest turn (k = −1, 0, 1)."""
    x = _turned(th, lo, hi)
    return max(lo - x, x - hi, 0.0)


@njit(**_OPTS)
def wrist_violation(W, axes, perp, lo, hi):
    """The wrist joints' limit violation [rad] of the wrist rotation W (3, 3) (numpy reference:
    :func:`robots.reachable_space.wrist_violations`): W = exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃])
    solved in closed form (subproblem 2 for a₃, then 1 for θ₃; two solutions), the smaller over
    them of the largest joint's distance outside [lo, hi] (0: reached inside the limits; inf: no
    solution)."""
    return wrist_angles(W, axes, perp, lo, hi, np.empty(3))


@njit(**_OPTS)
def wrist_angles(W, axes, perp, lo, hi, theta):
    """:func:`wrist_violation`, also writing the solution's angles (θ₁, θ₂, θ₃) into ``theta`` (3,):
    those of the smaller violation, each at its turn nearest its limits (unchanged when there is no
    solution)."""
    w1, w2, w3 = axes[0], axes[1], axes[2]
    q0 = W[0, 0] * w3[0] + W[0, 1] * w3[1] + W[0, 2] * w3[2]
    q1 = W[1, 0] * w3[0] + W[1, 1] * w3[1] + W[1, 2] * w3[2]
    q2 = W[2, 0] * w3[0] + W[2, 1] * w3[1] + W[2, 2] * w3[2]
    c12 = w1[0] * w2[0] + w1[1] * w2[1] + w1[2] * w2[2]
    c23 = w2[0] * w3[0] + w2[1] * w3[1] + w2[2] * w3[2]
    n0, n1, n2 = w1[1] * w2[2] - w1[2] * w2[1], w1[2] * w2[0] - w1[0] * w2[2], w1[0] * w2[1] - w1[1] * w2[0]
    den = c12 * c12 - 1.0
    q1w = q0 * w1[0] + q1 * w1[1] + q2 * w1[2]
    a = (c12 * c23 - q1w) / den
    b = (c12 * q1w - c23) / den
    g2 = (1.0 - a * a - b * b - 2.0 * a * b * c12) / (n0 * n0 + n1 * n1 + n2 * n2)
    if g2 < -1e-9:
        return np.inf
    g = math.sqrt(max(g2, 0.0))
    x = np.empty(3)
    best = np.inf
    for sgn in (1.0, -1.0):
        z0 = a * w1[0] + b * w2[0] + sgn * g * n0
        z1 = a * w1[1] + b * w2[1] + sgn * g * n1
        z2 = a * w1[2] + b * w2[2] + sgn * g * n2
        t2 = _angle_about(w2, w3[0], w3[1], w3[2], z0, z1, z2)
        t1 = _angle_about(w1, z0, z1, z2, q0, q1, q2)
        for i in range(3):
            x[i] = W[i, 0] * perp[0] + W[i, 1] * perp[1] + W[i, 2] * perp[2]
        _unrotate(w1, t1, x)
        _unrotate(w2, t2, x)
        t3 = _angle_about(w3, perp[0], perp[1], perp[2], x[0], x[1], x[2])
        v = max(_outside(t1, lo[0], hi[0]), _outside(t2, lo[1], hi[1]), _outside(t3, lo[2], hi[2]))
        if v < best:
            best = v
            theta[0], theta[1], theta[2] = _turned(t1, lo[0], hi[0]), _turned(t2, lo[1], hi[1]), _turned(t3, lo[2], hi[2])
    return best


@njit(**_OPTS)
def _nearest_wrist2(u, points, starts, lo, cell, dims, r2, axes, perp, wlo, whi, tol, cone, alo, ahi, stop_at_first,
                    witness):
    """Squared distance of the wrist centre u[:3] to the nearest reference wrist centre (points
    (n, 12): w, R₀ row by row) from whose arm posture the wrist turns the hand to the orientation
    u[3:9] (e_x, e_y) within ``tol`` [rad] of its limits, if below r2; else inf. With points (n, 13)
    (the axial reference, :func:`axial_queries`): rows and u (10,) turned to azimuth 0 about the
    first joint's axis, their azimuths in the last column; a point counts only when the first
    joint's turn u[9] − points[j, 12] lies in [alo, ahi]. ``cone`` (8,) = (d₀, cos α, d₁, cos β)
    (:func:`robots.reachable_space.wrist_cone`): a point whose wrist rotation W = R₀ᵀ R has
    W a₃ · d₀ < cos α or Wᵀ a₁ · d₁ < cos β is skipped before the closed form (no solution within
    the limits there). ``witness`` (>= 4,): the point's index and its wrist angles are written to its
    first four (:func:`wrist_angles`; unchanged when none counts)."""
    best = r2
    found = False
    R = np.empty((3, 3))
    for i in range(3):
        R[i, 0], R[i, 1] = u[3 + i], u[6 + i]
    R[0, 2] = u[4] * u[8] - u[5] * u[7]
    R[1, 2] = u[5] * u[6] - u[3] * u[8]
    R[2, 2] = u[3] * u[7] - u[4] * u[6]
    W = np.empty((3, 3))
    theta = np.empty(3)
    w1, w3 = axes[0], axes[2]
    v0 = R[0, 0] * w3[0] + R[0, 1] * w3[1] + R[0, 2] * w3[2]  # v = R a₃: W a₃ · d₀ = v · (R₀ d₀)
    v1 = R[1, 0] * w3[0] + R[1, 1] * w3[1] + R[1, 2] * w3[2]
    v2 = R[2, 0] * w3[0] + R[2, 1] * w3[1] + R[2, 2] * w3[2]
    y0 = R[0, 0] * cone[4] + R[0, 1] * cone[5] + R[0, 2] * cone[6]  # y = R d₁: Wᵀ a₁ · d₁ = (R₀ a₁) · y
    y1 = R[1, 0] * cone[4] + R[1, 1] * cone[5] + R[1, 2] * cone[6]
    y2 = R[2, 0] * cone[4] + R[2, 1] * cone[5] + R[2, 2] * cone[6]
    d0, d1, d2, cos_a, cos_b = cone[0], cone[1], cone[2], cone[3], cone[7]
    ids, gaps = _cells_within(u, lo, cell, dims, r2)
    for c in range(ids.shape[0]):
        if gaps[c] > best:
            continue
        cid = ids[c]
        for j in range(starts[cid], starts[cid + 1]):
            d = _position2(u, points, j)
            if d > best:
                continue
            if points.shape[1] > 12 and _outside(u[9] - points[j, 12], alo, ahi) > 0.0:
                continue
            if (v0 * (points[j, 3] * d0 + points[j, 4] * d1 + points[j, 5] * d2)
                    + v1 * (points[j, 6] * d0 + points[j, 7] * d1 + points[j, 8] * d2)
                    + v2 * (points[j, 9] * d0 + points[j, 10] * d1 + points[j, 11] * d2)) < cos_a:
                continue
            if (y0 * (points[j, 3] * w1[0] + points[j, 4] * w1[1] + points[j, 5] * w1[2])
                    + y1 * (points[j, 6] * w1[0] + points[j, 7] * w1[1] + points[j, 8] * w1[2])
                    + y2 * (points[j, 9] * w1[0] + points[j, 10] * w1[1] + points[j, 11] * w1[2])) < cos_b:
                continue
            for i in range(3):  # W = R₀ᵀ R
                for k in range(3):
                    W[i, k] = (points[j, 3 + i] * R[0, k] + points[j, 6 + i] * R[1, k]
                               + points[j, 9 + i] * R[2, k])
            if wrist_angles(W, axes, perp, wlo, whi, theta) <= tol:
                best = d
                found = True
                witness[0], witness[1], witness[2], witness[3] = j, theta[0], theta[1], theta[2]
                if stop_at_first:
                    return best
    return best if found else np.inf


@njit(**_OPTS)
def nearest_wrist_within(U, points, starts, lo, cell, dims, r, axes, perp, wlo, whi, tol, cone, alo=0.0, ahi=0.0):
    """(m, 9) rows (wrist centre, e_x, e_y) -> (m,) distance to the nearest reference wrist centre whose
    arm posture reaches the orientation within the wrist's limits (:func:`_nearest_wrist2`; inf beyond r)."""
    m = U.shape[0]
    out = np.empty(m)
    witness = np.empty(5)
    for i in range(m):
        out[i] = math.sqrt(_nearest_wrist2(U[i], points, starts, lo, cell, dims, r * r, axes, perp, wlo, whi, tol,
                                           cone, alo, ahi, False, witness))
    return out


@njit(**_OPTS)
def first_wrist_within(U, order, points, starts, lo, cell, dims, r, axes, perp, wlo, whi, tol, cone, alo, ahi, witness):
    """:func:`first_within` for the wrist-limit reference (:func:`nearest_wrist_within`'s rows); ``witness``
    (5,) gets the found row's :func:`first_wrist_witness` row (unchanged when none is found)."""
    for i in order:
        if _nearest_wrist2(U[i], points, starts, lo, cell, dims, r * r, axes, perp, wlo, whi, tol, cone, alo, ahi,
                           True, witness) < np.inf:
            _first_turn(U[i], points, alo, ahi, witness)
            return i
    return -1


@njit(**_OPTS)
def _first_turn(u, points, alo, ahi, witness):
    """witness[4] <- the first joint's turn ψ − ψ_j of the axial reference at its turn nearest [alo, ahi]
    (points (n, 13), u (10,), j = witness[0]); NaN for the wrist-limit reference (12 columns)."""
    if points.shape[1] > 12:
        witness[4] = _turned(u[9] - points[int(witness[0]), 12], alo, ahi)
    else:
        witness[4] = np.nan


@njit(**_OPTS)
def first_wrist_witness(U, points, starts, lo, cell, dims, r, axes, perp, wlo, whi, tol, cone, alo=0.0, ahi=0.0):
    """The reference point each row of U (:func:`nearest_wrist_within`'s rows) counts first: (m, 5) rows (its
    index in ``points``, the wrist angles θ₁, θ₂, θ₃ from it to the query's orientation (:func:`wrist_angles`),
    the axial reference's first-joint turn ψ − ψ_j or NaN), NaN where none lies within r. The walk visits the
    cells in increasing id and ``points`` is sorted by cell id, so it is the smallest index that counts (numpy
    reference :func:`robots.reachable_space.wrist_reference_distances` with ``return_witness``); the catch
    planner's stage 3 finds the same point (:func:`first_wrist_within`)."""
    m = U.shape[0]
    out = np.full((m, 5), np.nan)
    witness = np.empty(5)
    for i in range(m):
        if _nearest_wrist2(U[i], points, starts, lo, cell, dims, r * r, axes, perp, wlo, whi, tol, cone, alo, ahi,
                           True, witness) < np.inf:
            _first_turn(U[i], points, alo, ahi, witness)
            out[i] = witness
    return out


@njit(**_OPTS)
def axial_queries(U, frame):
    """(m, 9) rows (wrist centre, e_x, e_y) -> (m, 10): turned about the first joint's axis to azimuth 0,
    the azimuth appended (numpy reference :func:`robots.reachable_space.axial_rows`). ``frame`` (4, 3):
    the axis' point, its unit direction a, e₁ ⊥ a and e₂ = a × e₁ (azimuth ψ = atan2(v·e₂, v·e₁), v the
    wrist centre's offset ⊥ a)."""
    m = U.shape[0]
    out = np.empty((m, 10))
    p0, a, e1, e2 = frame[0], frame[1], frame[2], frame[3]
    for i in range(m):
        d = np.empty(3)
        for k in range(3):
            d[k] = U[i, k] - p0[k]
        h = d[0] * a[0] + d[1] * a[1] + d[2] * a[2]
        x = d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2]
        y = d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2]
        psi = math.atan2(y, x)
        rho = math.sqrt(x * x + y * y)
        for k in range(3):
            out[i, k] = p0[k] + h * a[k] + rho * e1[k]
        for b in (3, 6):
            v = np.empty(3)
            for k in range(3):
                v[k] = U[i, b + k]
            _unrotate(a, psi, v)
            for k in range(3):
                out[i, b + k] = v[k]
        out[i, 9] = psi
    return out

