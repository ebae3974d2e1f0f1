"""Compiled (numba) kernels of :class:`robots.catch_planner.CatchPlanner`.

The numpy reference they are tested against is ``CatchPlanner(..., compiled=False)``
(:meth:`robots.catch_planner.CatchPlanner.plan` with its ``_refine``): read that first. These
kernels compute the same stages with loops over scalars, and :func:`plan` runs all of them in
one call, so that a plan costs one call's overhead instead of a few hundred numpy calls':

* :func:`object_frames`: :func:`robots.catch_planner.candidate_poses`'s input checks and
  object frames (rotations from quaternions) for a time to reach given as a number;
* :func:`seed_stage`: the graspable means carried to the world at every candidate time, their
  wrist-centre term (+ the precomputed graspable term, − the turn penalty), the ``n_times`` best
  times by it (ranked by the largest wrist-component term, without exponentials), the 9-D reachable term of the ``n_seeds`` best seeds of each kept time, the best
  seed per kept time;
* :func:`refine`: the fixed-point (mean-shift) steps of the product of the three mixtures, each
  projected back onto poses, and the final three log densities (the seed kept where the steps
  did not improve it);
* :func:`plan`: both, the pick of the catch and the check of the best candidates against the
  reference babbling (:func:`robots._reachable_space_kernels.first_within`), then, where none
  passes, of the kept times' other seeds (``n_extra``).

The module runs past 500 lines because the 9-D mixture term is written out (the vectorised
loop) and the whole plan, input stage included, is one compiled call beside its parts.

A mixture (over d = 3 or 9 features) is passed in a transposed layout, the component index
last (the innermost loops run over components, written out for d = 3 and 9 so that the
compiler vectorises them): ``means`` (d, K), ``tri`` (d (d + 1) / 2, K) — the lower triangles
of the inverses L⁻¹ of the lower Cholesky factors of the covariances, row by row
(L⁻¹₀₀, L⁻¹₁₀, L⁻¹₁₁, L⁻¹₂₀, ...) — and ``log_c`` (K,) = log π_k −
Σ log diag L_k − d/2 log 2π; the refinement also takes the precisions (K, d, d) and the
precision-weighted means (K, d) (component index first).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robots._reachable_space_kernels import axial_queries, first_within, first_wrist_within

_OPTS = dict(cache=True, nogil=True, fastmath=False)
# the mixtures' terms: finite inputs (checked) and finite terms, so the loops over the components
# may reorder the max and contract products into fused multiply-adds (both vectorise then)
_OPTS_TERMS = dict(cache=True, nogil=True, fastmath={"nnan", "ninf", "contract"})
_CUT = -50.0  # log-terms this far below the largest are not exponentiated


@njit(**_OPTS_TERMS)
def _terms3(z, means_t, tri, log_c, out):
    """out[k] = log π_k N(z; μ_k, Σ_k), k < K, for a 3-D mixture; returns max_k out[k]."""
    K = means_t.shape[1]
    z0, z1, z2 = z[0], z[1], z[2]
    for k in range(K):
        a0 = z0 - means_t[0, k]
        a1 = z1 - means_t[1, k]
        a2 = z2 - means_t[2, k]
        u0 = tri[0, k] * a0
        u1 = tri[1, k] * a0 + tri[2, k] * a1
        u2 = tri[3, k] * a0 + tri[4, k] * a1 + tri[5, k] * a2
        out[k] = log_c[k] - 0.5 * (u0 * u0 + u1 * u1 + u2 * u2)
    best = -np.inf
    for k in range(K):
        if out[k] > best:
            best = out[k]
    return best


@njit(**_OPTS_TERMS)
def _terms9(z, means_t, tri, log_c, out):
    """:func:`_terms3` for a 9-D mixture: u = L⁻¹ (z − μ_k) row by row, written out (45 products) so
    that the loop over the components is one straight block the compiler vectorises."""
    z0, z1, z2, z3, z4, z5, z6, z7, z8 = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8]
    for k in range(means_t.shape[1]):
        a0 = z0 - means_t[0, k]
        a1 = z1 - means_t[1, k]
        a2 = z2 - means_t[2, k]
        a3 = z3 - means_t[3, k]
        a4 = z4 - means_t[4, k]
        a5 = z5 - means_t[5, k]
        a6 = z6 - means_t[6, k]
        a7 = z7 - means_t[7, k]
        a8 = z8 - means_t[8, k]
        u0 = tri[0, k] * a0
        u1 = tri[1, k] * a0 + tri[2, k] * a1
        u2 = tri[3, k] * a0 + tri[4, k] * a1 + tri[5, k] * a2
        u3 = tri[6, k] * a0 + tri[7, k] * a1 + tri[8, k] * a2 + tri[9, k] * a3
        u4 = tri[10, k] * a0 + tri[11, k] * a1 + tri[12, k] * a2 + tri[13, k] * a3 + tri[14, k] * a4
        u5 = tri[15, k] * a0 + tri[16, k] * a1 + tri[17, k] * a2 + tri[18, k] * a3 + tri[19, k] * a4 \
              + tri[20, k] * a5
        u6 = tri[21, k] * a0 + tri[22, k] * a1 + tri[23, k] * a2 + tri[24, k] * a3 + tri[25, k] * a4 \
              + tri[26, k] * a5 + tri[27, k] * a6
        u7 = tri[28, k] * a0 + tri[29, k] * a1 + tri[30, k] * a2 + tri[31, k] * a3 + tri[32, k] * a4 \
              + tri[33, k] * a5 + tri[34, k] * a6 + tri[35, k] * a7
        u8 = tri[36, k] * a0 + tri[37, k] * a1 + tri[38, k] * a2 + tri[39, k] * a3 + tri[40, k] * a4 \
              + tri[41, k] * a5 + tri[42, k] * a6 + tri[43, k] * a7 + tri[44, k] * a8
        out[k] = log_c[k] - 0.5 * (u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3 + u4 * u4 + u5 * u5 + u6 * u6 + u7 * u7 \
                                   + u8 * u8)
    best = -np.inf
    for k in range(means_t.shape[1]):
        if out[k] > best:
            best = out[k]
    return best


@njit(**_OPTS)
def _log_terms(z, means_t, tri, log_c, out):
    """out[:K] <- log π_k N(z; μ_k, Σ_k) of a 3-D or 9-D mixture; returns their max."""
    if means_t.shape[0] == 3:
        return _terms3(z, means_t, tri, log_c, out)
    return _terms9(z, means_t, tri, log_c, out)


@njit(**_OPTS)
def _log_sum(out, m, K):
    """log Σ_k exp(out[k]) given m = max_k out[k]."""
    tot = 0.0
    for k in range(K):
        if out[k] - m > _CUT:  # exp(−50) < 2e-22: below the sum's (≥ 1) last bit
            tot += math.exp(out[k] - m)
    return m + math.log(tot)


@njit(**_OPTS)
def _log_density(z, means, tri, log_c, buf):
    return _log_sum(buf, _log_terms(z, means, tri, log_c, buf), means.shape[1])


@njit(**_OPTS)
def _responsibilities(z, means, tri, log_c, buf):
    """buf[:K] <- the responsibilities γ_k of z (buf: (K,) scratch)."""
    m = _log_terms(z, means, tri, log_c, buf)
    tot = 0.0
    K = means.shape[1]
    for k in range(K):
        buf[k] = math.exp(buf[k] - m) if buf[k] - m > _CUT else 0.0
        tot += buf[k]
    for k in range(K):
        buf[k] /= tot


@njit(**_OPTS)
def _turn(R_hand, ex, ey):
    """Rotation angle between R_hand and the frame (ex, ey, ex × ey)."""
    ez0 = ex[1] * ey[2] - ex[2] * ey[1]
    ez1 = ex[2] * ey[0] - ex[0] * ey[2]
    ez2 = ex[0] * ey[1] - ex[1] * ey[0]
    tr = (ex[0] * R_hand[0, 0] + ex[1] * R_hand[1, 0] + ex[2] * R_hand[2, 0]
          + ey[0] * R_hand[0, 1] + ey[1] * R_hand[1, 1] + ey[2] * R_hand[2, 1]
          + ez0 * R_hand[0, 2] + ez1 * R_hand[1, 2] + ez2 * R_hand[2, 2])
    c = 0.5 * (tr - 1.0)
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    return math.acos(c)


@njit(**_OPTS)
def _motion(H, w_turn, w_move, z):
    """w_turn × the rotation angle between H (4, 4) and the pose z (p, e_x, e_y, …) + w_move × ‖p − H's position‖."""
    out = w_turn * _turn(H, z[3:6], z[6:9])
    if w_move > 0.0:
        out += w_move * math.sqrt((z[0] - H[0, 3]) ** 2 + (z[1] - H[1, 3]) ** 2 + (z[2] - H[2, 3]) ** 2)
    return out


@njit(**_OPTS)
def _carry(R, p, g_rows, i, j, r0, r1, out):
    """out[3 r : 3 r + 3] <- R_i g_rows[j, r] (+ p_i for the position rows 0 and 3), r0 <= r < r1."""
    for r in range(r0, r1):
        g0, g1, g2 = g_rows[j, r, 0], g_rows[j, r, 1], g_rows[j, r, 2]
        for a in range(3):
            v = R[i, a, 0] * g0 + R[i, a, 1] * g1 + R[i, a, 2] * g2
            if r == 0 or r == 3:
                v += p[i, a]
            out[3 * r + a] = v


@njit(**_OPTS)
def seed_stage(R, p, g_rows, g_at_own, w_means, w_tri, w_logc, r_means, r_tri, r_logc,
               n_times, n_seeds, hand, w_turn, use_turn, w_move):
    """Stage 1 over the n feasible times (R (n, 3, 3), p (n, 3)).

    ``use_turn``: every seed's score is penalised by w_turn × its rotation angle from the hand
    pose ``hand`` (4, 4) + w_move × its distance from the hand's position (:func:`_motion`).

    With ``n_times`` < n the times are ranked by their best seed's largest wrist-component
    term (max_k log π_k N(w; μ_k, Σ_k), no exponential) + graspable term − turn penalty. The
    wrist-centre terms of every seed are computed once (the ranking's maxima and, for the kept
    times, the log densities); the seeds' other rows (position and orientation) only where
    they are needed (the turn penalty, the kept times).

    Returns
    -------
    keep : (n_kept,) int64
        The kept times (ascending indices into R, p).
    score : (n_kept,)
        The best seed's log p_R + log p_W + log p_G.
    rank : (n_kept,)
        The same minus the turn penalty (= score without it).
    Z : (n_kept, 9)
        The best seed's features.
    seed_Z : (n_kept, k, 9)
        The features of the k = min(n_seeds, K_g) evaluated seeds of each kept time.
    seed_terms : (n_kept, k, 3)
        Their log p_R, log p_W, log p_G.
    seed_rank : (n_kept, k)
        Their sum minus the turn penalty.
    rest_cols : (n_kept, K_g − k) int64
        The other seeds of each kept time (indices into ``g_rows``), best first by their wrist and
        graspable terms − turn penalty (the extra candidates of :func:`plan`'s ``n_extra``).
    rest_pre : (n_kept, K_g − k)
        Their log p_W + log p_G.
    rest_sel : (n_kept, K_g − k)
        The same minus the turn penalty.
    """
    n = R.shape[0]
    Kg = g_rows.shape[0]
    Kw = w_means.shape[1]
    wterm = np.empty((n, Kg, Kw))  # the wrist-centre log-terms of every seed
    wmax = np.empty((n, Kg))
    turn = np.zeros((n, Kg))
    hard = np.empty(n)
    seed = np.empty(12)
    prune = n_times < n
    for i in range(n):
        bi = -np.inf
        for j in range(Kg):
            if use_turn:
                _carry(R, p, g_rows, i, j, 0, 4, seed)
                turn[i, j] = _motion(hand, w_turn, w_move, seed)
            else:
                _carry(R, p, g_rows, i, j, 3, 4, seed)
            wmax[i, j] = _terms3(seed[9:12], w_means, w_tri, w_logc, wterm[i, j])
            v = wmax[i, j] + g_at_own[j] - turn[i, j]
            if v > bi:
                bi = v
        hard[i] = bi
    if prune:
        keep = np.sort(np.argsort(-hard, kind="mergesort")[:n_times])
    else:
        keep = np.arange(n)
    nk = keep.size
    k = min(n_seeds, Kg)
    score = np.empty(nk)
    rank = np.empty(nk)
    Z = np.empty((nk, 9))
    seed_Z = np.empty((nk, k, 9))
    seed_terms = np.empty((nk, k, 3))
    seed_rank = np.empty((nk, k))
    rest_cols = np.empty((nk, Kg - k), np.int64)
    rest_pre = np.empty((nk, Kg - k))
    rest_sel = np.empty((nk, Kg - k))
    pre = np.empty(Kg)
    sel = np.empty(Kg)
    rbuf = np.empty(r_means.shape[1])
    for ii in range(nk):
        i = keep[ii]
        for j in range(Kg):  # the wrist-centre density of every seed of the kept time
            pre[j] = _log_sum(wterm[i, j], wmax[i, j], Kw) + g_at_own[j]
            sel[j] = pre[j] - turn[i, j]
        order = np.argsort(-sel, kind="mergesort")
        cols = order[:k]
        for c in range(Kg - k):
            j = order[k + c]
            rest_cols[ii, c], rest_pre[ii, c], rest_sel[ii, c] = j, pre[j], sel[j]
        br = -np.inf
        for c in range(k):
            j = cols[c]
            _carry(R, p, g_rows, i, j, 0, 3, seed_Z[ii, c])
            lr = _log_density(seed_Z[ii, c], r_means, r_tri, r_logc, rbuf)
            s = lr + pre[j]
            s_sel = s - (pre[j] - sel[j])
            seed_terms[ii, c, 0] = lr
            seed_terms[ii, c, 1] = pre[j] - g_at_own[j]
            seed_terms[ii, c, 2] = g_at_own[j]
            seed_rank[ii, c] = s_sel
            if c == 0 or s_sel > br:
                score[ii], br = s, s_sel
                Z[ii] = seed_Z[ii, c]
        rank[ii] = br
    return keep, score, rank, Z, seed_Z, seed_terms, seed_rank, rest_cols, rest_pre, rest_sel


@njit(**_OPTS)
def _project(z, out):
    """out (12,) <- (p, a, b, a × b): the nearest pose's features (Gram–Schmidt) and e_z."""
    na = math.sqrt(z[3] * z[3] + z[4] * z[4] + z[5] * z[5])
    for i in range(3):
        out[i] = z[i]
        out[3 + i] = z[3 + i] / na
    d = out[3] * z[6] + out[4] * z[7] + out[5] * z[8]
    for i in range(3):
        out[6 + i] = z[6 + i] - d * out[3 + i]
    nb = math.sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8])
    for i in range(3):
        out[6 + i] /= nb
    out[9] = out[4] * out[8] - out[5] * out[7]
    out[10] = out[5] * out[6] - out[3] * out[8]
    out[11] = out[3] * out[7] - out[4] * out[6]


@njit(**_OPTS)
def _solve_spd(H, h):
    """h <- H⁻¹ h for a symmetric positive definite H (9, 9) (a sum of precisions), by Cholesky in
    place (H's lower triangle is overwritten): no allocation, unlike np.linalg.solve."""
    n = H.shape[0]
    for j in range(n):
        d = H[j, j]
        for k in range(j):
            d -= H[j, k] * H[j, k]
        d = math.sqrt(d)
        H[j, j] = d
        for i in range(j + 1, n):
            v = H[i, j]
            for k in range(j):
                v -= H[i, k] * H[j, k]
            H[i, j] = v / d
    for i in range(n):  # L y = h
        v = h[i]
        for k in range(i):
            v -= H[i, k] * h[k]
        h[i] = v / H[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        v = h[i]
        for k in range(i + 1, n):
            v -= H[k, i] * h[k]
        h[i] = v / H[i, i]


@njit(**_OPTS)
def _terms(zz, Rm, pm, c, r_means, r_tri, r_logc, w_means, w_tri, w_logc, g_means, g_tri, g_logc,
           rbuf, wbuf, gbuf, wpt, zo):
    """(log p_R, log p_W, log p_G) of the projected features zz (12,) at the object frame (Rm, pm)."""
    for a in range(3):
        wpt[a] = zz[a] + c[0] * zz[3 + a] + c[1] * zz[6 + a] + c[2] * zz[9 + a]
    for blk in range(3):
        for a in range(3):
            acc = 0.0
            for b in range(3):
                v = zz[3 * blk + b] - (pm[b] if blk == 0 else 0.0)
                acc += Rm[b, a] * v
            zo[3 * blk + a] = acc
    return (_log_density(zz, r_means, r_tri, r_logc, rbuf), _log_density(wpt, w_means, w_tri, w_logc, wbuf),
            _log_density(zo, g_means, g_tri, g_logc, gbuf))


@njit(**_OPTS)
def refine(Z, R, p, c, r_means, r_tri, r_logc, r_prec, r_pm, w_means, w_tri, w_logc, w_prec, w_pm,
           g_means, g_tri, g_logc, g_prec, g_pm, n_iter, hand, w_turn, use_turn, w_move):
    """Stage 2 for m rows (Z (m, 9) seeds at object frames R (m, 3, 3), p (m, 3)).

    Returns
    -------
    Zout : (m, 9)
        The better (by total − turn penalty) of the projected seed and the refined pose.
    lr, lw, lg : (m,)
        Its three log densities.
    """
    m = Z.shape[0]
    Kr, Kw, Kg = r_means.shape[1], w_means.shape[1], g_means.shape[1]
    rbuf, wbuf, gbuf = np.empty(Kr), np.empty(Kw), np.empty(Kg)
    wpt, zo = np.empty(3), np.empty(9)
    Zout = np.empty((m, 9))
    lr, lw, lg = np.empty(m), np.empty(m), np.empty(m)
    z0 = np.empty(12)
    z = np.empty(12)
    al = np.array([1.0, c[0], c[1]])
    H = np.empty((9, 9))
    h = np.empty(9)
    H3 = np.empty((3, 3))
    h3 = np.empty(3)
    Gs = np.empty((9, 9))
    gs = np.empty(9)
    for row in range(m):
        Rm, pm = R[row], p[row]
        _project(Z[row], z0)
        z[:] = z0
        for _ in range(n_iter):
            for a in range(3):
                wpt[a] = z[a] + c[0] * z[3 + a] + c[1] * z[6 + a] + c[2] * z[9 + a]
            for blk in range(3):
                for a in range(3):
                    acc = 0.0
                    for b in range(3):
                        acc += Rm[b, a] * (z[3 * blk + b] - (pm[b] if blk == 0 else 0.0))
                    zo[3 * blk + a] = acc
            _responsibilities(z, r_means, r_tri, r_logc, rbuf)
            _responsibilities(wpt, w_means, w_tri, w_logc, wbuf)
            _responsibilities(zo, g_means, g_tri, g_logc, gbuf)
            H[:] = 0.0
            h[:] = 0.0
            for k in range(Kr):
                g = rbuf[k]
                for i in range(9):
                    h[i] += g * r_pm[k, i]
                    for j in range(9):
                        H[i, j] += g * r_prec[k, i, j]
            H3[:] = 0.0
            h3[:] = 0.0
            for k in range(Kw):
                g = wbuf[k]
                for i in range(3):
                    h3[i] += g * w_pm[k, i]
                    for j in range(3):
                        H3[i, j] += g * w_prec[k, i, j]
            for i in range(3):  # h3 -= H3 (c_z e_z)
                acc = 0.0
                for j in range(3):
                    acc += H3[i, j] * c[2] * z[9 + j]
                h3[i] -= acc
            for bi in range(3):
                for bj in range(3):
                    f = al[bi] * al[bj]
                    for i in range(3):
                        for j in range(3):
                            H[3 * bi + i, 3 * bj + j] += f * H3[i, j]
                for i in range(3):
                    h[3 * bi + i] += al[bi] * h3[i]
            Gs[:] = 0.0
            gs[:] = 0.0
            for k in range(Kg):
                g = gbuf[k]
                for i in range(9):
                    gs[i] += g * g_pm[k, i]
                    for j in range(9):
                        Gs[i, j] += g * g_prec[k, i, j]
            # Hg = B Gs Bᵀ (B = diag(R, R, R)); h += B gs + Hg (p, 0, 0)
            for bi in range(3):
                for bj in range(3):
                    for i in range(3):
                        for j in range(3):
                            acc = 0.0
                            for a in range(3):
                                for b in range(3):
                                    acc += Rm[i, a] * Gs[3 * bi + a, 3 * bj + b] * Rm[j, b]
                            H[3 * bi + i, 3 * bj + j] += acc
                            if bj == 0:
                                h[3 * bi + i] += acc * pm[j]
                for i in range(3):
                    acc = 0.0
                    for a in range(3):
                        acc += Rm[i, a] * gs[3 * bi + a]
                    h[3 * bi + i] += acc
            _solve_spd(H, h)
            _project(h, z)
        t0 = _terms(z0, Rm, pm, c, r_means, r_tri, r_logc, w_means, w_tri, w_logc, g_means, g_tri, g_logc,
                    rbuf, wbuf, gbuf, wpt, zo)
        t1 = _terms(z, Rm, pm, c, r_means, r_tri, r_logc, w_means, w_tri, w_logc, g_means, g_tri, g_logc,
                    rbuf, wbuf, gbuf, wpt, zo)
        s0 = t0[0] + t0[1] + t0[2]
        s1 = t1[0] + t1[1] + t1[2]
        if use_turn:
            s0 -= _motion(hand, w_turn, w_move, z0)
            s1 -= _motion(hand, w_turn, w_move, z)
        if s1 >= s0:
            Zout[row] = z[:9]
            lr[row], lw[row], lg[row] = t1
        else:
            Zout[row] = z0[:9]
            lr[row], lw[row], lg[row] = t0
    return Zout, lr, lw, lg


@njit(**_OPTS)
def object_frames(t, X, now, ttr, R, p, feasible):
    """:func:`robots.catch_planner.candidate_poses` for a number ``ttr``: the object frames R (T, 3, 3),
    p (T, 3) and ``feasible`` (T,) written in place from the candidate times t (T,) and the object
    poses X, (T, 4, 4) or states (T, >= 7) (position, quaternion w x y z, ...).

    Returns 0, or 1 where candidate_poses would refuse the input (times not finite or not strictly
    increasing, poses not finite, rotation blocks not orthonormal within 1e-4, quaternions not
    unit within 1e-3): the caller then lets candidate_poses raise its error.
    """
    T = t.shape[0]
    for i in range(T):
        if not math.isfinite(t[i]) or (i > 0 and not t[i] > t[i - 1]):
            return 1
    if X.ndim == 3:
        for i in range(T):
            for a in range(4):
                for b in range(4):
                    if not math.isfinite(X[i, a, b]):
                        return 1
            err = 0.0
            for a in range(3):
                p[i, a] = X[i, a, 3]
                for b in range(3):
                    R[i, a, b] = X[i, a, b]
                    acc = -1.0 if a == b else 0.0
                    for c in range(3):
                        acc += X[i, c, a] * X[i, c, b]
                    err = max(err, abs(acc))
            det = (R[i, 0, 0] * (R[i, 1, 1] * R[i, 2, 2] - R[i, 1, 2] * R[i, 2, 1])
                   - R[i, 0, 1] * (R[i, 1, 0] * R[i, 2, 2] - R[i, 1, 2] * R[i, 2, 0])
                   + R[i, 0, 2] * (R[i, 1, 0] * R[i, 2, 1] - R[i, 1, 1] * R[i, 2, 0]))
            if err > 1e-4 or abs(det - 1.0) > 1e-4:
                return 1
    else:
        for i in range(T):
            for a in range(7):
                if not math.isfinite(X[i, a]):
                    return 1
            n = math.sqrt(X[i, 3] ** 2 + X[i, 4] ** 2 + X[i, 5] ** 2 + X[i, 6] ** 2)
            if abs(n - 1.0) > 1e-3:
                return 1
            w, x, y, z = X[i, 3] / n, X[i, 4] / n, X[i, 5] / n, X[i, 6] / n
            R[i, 0, 0] = w * w + x * x - y * y - z * z
            R[i, 0, 1] = 2.0 * (x * y - w * z)
            R[i, 0, 2] = 2.0 * (x * z + w * y)
            R[i, 1, 0] = 2.0 * (x * y + w * z)
            R[i, 1, 1] = w * w - x * x + y * y - z * z
            R[i, 1, 2] = 2.0 * (y * z - w * x)
            R[i, 2, 0] = 2.0 * (x * z - w * y)
            R[i, 2, 1] = 2.0 * (y * z + w * x)
            R[i, 2, 2] = w * w - x * x - y * y + z * z
            for a in range(3):
                p[i, a] = X[i, a]
    for i in range(T):
        feasible[i] = (t[i] - now) >= ttr
    return 0


@njit(**_OPTS)
def _gates(lr, lw, lg, thr):
    return lr >= thr[0] and lw >= thr[1] and lg >= thr[2]


@njit(**_OPTS)
def _wrist_row(src, c, out):
    """out (9,) <- (wrist centre p + R c, e_x, e_y) of the pose features src (9,): a reference query."""
    for a in range(9):
        out[a] = src[a]
    ez0 = src[4] * src[8] - src[5] * src[7]
    ez1 = src[5] * src[6] - src[3] * src[8]
    ez2 = src[3] * src[7] - src[4] * src[6]
    out[0] = src[0] + c[0] * src[3] + c[1] * src[6] + c[2] * ez0
    out[1] = src[1] + c[0] * src[4] + c[1] * src[7] + c[2] * ez1
    out[2] = src[2] + c[0] * src[5] + c[1] * src[8] + c[2] * ez2


@njit(**_OPTS)
def _first_reachable(U, start, ref_kind, ref_scale, ref_points, ref_starts, ref_lo, ref_cell, ref_dims, ref_r,
                     ref_axes, ref_perp, ref_wlo, ref_whi, ref_tol, ref_cone, ref_alim, witness):
    """The first row ≥ ``start`` of the reference queries U (:func:`_wrist_row` rows; for ``ref_kind`` 2 turned
    by :func:`axial_queries`) with a reference point within the radius (:func:`first_wrist_within`,
    :func:`first_within`); −1 if none. ``witness`` (5,): that point (:func:`first_wrist_witness`'s row; the
    wrist-limit references only)."""
    order = np.arange(start, U.shape[0])
    if ref_kind == 0:
        return first_within(U, order, ref_scale, ref_points, ref_starts, ref_lo, ref_cell, ref_dims, ref_r)
    return first_wrist_within(U, order, ref_points, ref_starts, ref_lo, ref_cell, ref_dims, ref_r, ref_axes, ref_perp,
                              ref_wlo, ref_whi, ref_tol, ref_cone, ref_alim[0], ref_alim[1], witness)


@njit(**_OPTS)
def plan(R, p, feasible, g_rows, g_at_own, c, r_means, r_tri, r_logc, r_prec, r_pm, w_means, w_tri, w_logc,
         w_prec, w_pm, g_means, g_tri, g_logc, g_prec, g_pm, thr, n_times, n_seeds, n_refine, n_iter,
         hand, w_turn, use_turn, w_move, n_check, n_extra, ref_kind, ref_scale, ref_points, ref_starts, ref_lo, ref_cell,
         ref_dims, ref_r, ref_axes, ref_perp, ref_wlo, ref_whi, ref_tol, ref_cone, ref_frame, ref_alim, scores, out):
    """The whole of :meth:`robots.catch_planner.CatchPlanner.plan` after its input checks, in one call.

    R (T, 3, 3), p (T, 3), feasible (T,): :func:`object_frames`; ``thr`` (3,) the gates (pose,
    wrist centre, grasp); ``n_check`` 0: no reference check (stage 3), else the reference grid
    of :mod:`robots._reachable_space_kernels` (``ref_*``: ``ReachableSpace.reference_grid``; kind 0
    the pose metric, :func:`first_within`, kind 1 the wrist limits, :func:`first_wrist_within`, kind 2
    the axial wrist-limit reference, the queries turned by :func:`axial_queries` first); ``n_extra`` > 0: when
    none of those passes, up to ``n_extra`` of the kept times' other seeds (not among the ``n_seeds`` whose 9-D
    term stage 1 evaluated) that pass the wrist and grasp gates, best by those two terms first, against the
    reference, the 9-D gate checked for the first that passes it (and the next where that fails). Writes ``scores`` (T,) (the best seed
    score per time, −inf where not evaluated) and ``out`` (18,) = the catch's features (9,),
    total, log p_R, log p_W, log p_G, and the reference point its stage-3 check found
    (:func:`first_wrist_witness`'s row (5,): NaN without one, or for the pose metric).

    Returns
    -------
    catchable : bool
    k : int
        The catch's index into the times (−1: no time is feasible; ``out`` untouched).
    """
    T = R.shape[0]
    for i in range(T):
        scores[i] = -np.inf
    idx = np.flatnonzero(feasible)
    if idx.size == 0:
        return False, -1
    Rf, pf = R[idx], p[idx]
    keep, sc, rank, Zs, sZ, sT, sR, rC, rP, rS = seed_stage(Rf, pf, g_rows, g_at_own, w_means, w_tri, w_logc,
                                                            r_means, r_tri, r_logc, n_times, n_seeds, hand, w_turn,
                                                            use_turn, w_move)
    nk = keep.size
    for ii in range(nk):
        scores[idx[keep[ii]]] = sc[ii]
    top = np.argsort(-rank, kind="mergesort")[:min(n_refine, nk)]
    m = top.size
    kt = keep[top]
    Z, lr, lw, lg = refine(Zs[top], Rf[kt], pf[kt], c, r_means, r_tri, r_logc, r_prec, r_pm, w_means, w_tri,
                           w_logc, w_prec, w_pm, g_means, g_tri, g_logc, g_prec, g_pm, n_iter, hand, w_turn,
                           use_turn, w_move)
    # the best refined pose, by total − motion penalty, among those that pass the gates (any if none does)
    pick, best, pick_ok = 0, -np.inf, False
    sel_refined = np.empty(m)
    ok_refined = np.empty(m, np.bool_)
    for i in range(m):
        s = lr[i] + lw[i] + lg[i]
        if use_turn:
            s -= _motion(hand, w_turn, w_move, Z[i])
        ok = _gates(lr[i], lw[i], lg[i], thr)
        sel_refined[i], ok_refined[i] = s, ok
        if (ok and not pick_ok) or (ok == pick_ok and s > best):
            pick, best, pick_ok = i, s, ok
    zp = Z[pick]
    t_pick = top[pick]
    terms = (lr[pick], lw[pick], lg[pick])
    catchable = pick_ok
    witness = np.full(5, np.nan)  # the stage-3 catch's reference point (first_wrist_witness's row)
    if n_check > 0:  # stage 3: the best candidates that pass the gates, best first, against the babbled poses
        k = sZ.shape[1]
        n_all = m + nk * k
        sel = np.empty(n_all)
        for i in range(m):
            sel[i] = sel_refined[i] if ok_refined[i] else np.nan
        for ii in range(nk):
            for j in range(k):
                q = m + ii * k + j
                sel[q] = sR[ii, j]
                if not _gates(sT[ii, j, 0], sT[ii, j, 1], sT[ii, j, 2], thr):
                    sel[q] = np.nan
        cand = np.flatnonzero(~np.isnan(sel))
        order = cand[np.argsort(-sel[cand], kind="mergesort")[:n_check]]
        U = np.empty((order.size, 9))
        for q in range(order.size):
            o = order[q]
            _wrist_row(Z[o] if o < m else sZ[(o - m) // k, (o - m) % k], c, U[q])
        j = _first_reachable(axial_queries(U, ref_frame) if ref_kind == 2 else U, 0, ref_kind, ref_scale, ref_points,
                             ref_starts, ref_lo, ref_cell, ref_dims, ref_r, ref_axes, ref_perp, ref_wlo, ref_whi,
                             ref_tol, ref_cone, ref_alim, witness)
        catchable = j >= 0
        if catchable:
            o = order[j]
            if o < m:
                zp, t_pick, terms = Z[o], top[o], (lr[o], lw[o], lg[o])
            else:
                ii, jj = (o - m) // k, (o - m) % k
                zp, t_pick, terms = sZ[ii, jj], ii, (sT[ii, jj, 0], sT[ii, jj, 1], sT[ii, jj, 2])
        elif n_extra > 0:  # the kept times' other seeds, best by their wrist and graspable terms
            nr = rC.shape[1]
            sel2 = np.empty(nk * nr)
            for ii in range(nk):
                for jj in range(nr):
                    g = g_at_own[rC[ii, jj]]
                    ok = rP[ii, jj] - g >= thr[1] and g >= thr[2]
                    sel2[ii * nr + jj] = rS[ii, jj] if ok else np.nan
            cand = np.flatnonzero(~np.isnan(sel2))
            order = cand[np.argsort(-sel2[cand], kind="mergesort")[:n_extra]]
            Z2, U = np.empty((order.size, 9)), np.empty((order.size, 9))
            for q in range(order.size):
                ii, jj = order[q] // nr, order[q] % nr
                _carry(Rf, pf, g_rows, keep[ii], rC[ii, jj], 0, 3, Z2[q])
                _wrist_row(Z2[q], c, U[q])
            Q = axial_queries(U, ref_frame) if ref_kind == 2 else U
            rbuf = np.empty(r_means.shape[1])
            j = 0
            while j < order.size:  # the 9-D gate of a seed that passes the reference (rarely fails)
                j = _first_reachable(Q, j, ref_kind, ref_scale, ref_points, ref_starts, ref_lo, ref_cell, ref_dims,
                                     ref_r, ref_axes, ref_perp, ref_wlo, ref_whi, ref_tol, ref_cone, ref_alim, witness)
                if j < 0:
                    break
                lr2 = _log_density(Z2[j], r_means, r_tri, r_logc, rbuf)
                if lr2 >= thr[0]:
                    ii, jj = order[j] // nr, order[j] % nr
                    g = g_at_own[rC[ii, jj]]
                    zp, t_pick, terms, catchable = Z2[j], ii, (lr2, rP[ii, jj] - g, g), True
                    break
                j += 1
    for a in range(9):
        out[a] = zp[a]
    out[9] = terms[0] + terms[1] + terms[2]
    out[10], out[11], out[12] = terms
    for a in range(5):
        out[13 + a] = witness[a] if catchable and n_check > 0 else np.nan
    return catchable, idx[keep[t_pick]]
