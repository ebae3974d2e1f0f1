"""Compiled (numba) kernels of :class:`probmp.regression.lwpr.LWPR`: the per-sample update
and the prediction, working in place on packed receptive-field rows.

This is a private sibling of :mod:`probmp.regression.lwpr`, which holds the estimator;
:mod:`probmp.regression.lwpr_reference` is a short, readable numpy implementation of the
same algorithm, with named fields, that the tests compare these kernels against.

The algorithm (Vijayakumar, D'Souza & Schaal, "Incremental online learning in high
dimensions", Neural Computation 17 (2005), with the update rules, safety heuristics and
defaults of the reference C library of Klanke & Vijayakumar: ``lwpr_aux_update_one``).
Each output has its own receptive fields (RFs); RF r has a centre c, a distance metric
D = MᵀM (M upper triangular), the activation w(x) = exp(−½ (x − c)ᵀ D (x − c)) (or the
bisquare (1 − q/4)²), and a local linear model fitted by incremental partial least
squares (PLS) with forgetting. An update with one sample (x, y), for one output
(:func:`update_output`):

1. computes all activations; every RF with w > :data:`W_UPDATE` is updated
   (``_update_rf``): the weighted means of x and y and the PLS statistics of each
   projection in use (``_update_regression``); the prediction error e and the
   leave-one-out residuals e_cv,j; when the RF has seen enough data (the library's
   derivOk, n_data·(1 − λ) > 0.1) the error sums; then — with ``update_D`` and derivOk —
   a gradient step of M on the stochastic leave-one-out cost
   J = (1/W) Σ w e_cv²/(1 − h)² + (γ/n) Σ D_ij² (``_update_distance_metric``), with the
   incremental delta-bar-delta meta learning of the rates α = exp(b) when ``meta``
   (``_meta_step``); a step larger than 10% of the largest |M_ij| is skipped and its
   rate halved (``guard_metric``: also a diagonal step larger than 10% of |M_ii|);
2. adds a PLS projection when the leave-one-out MSE with j + 1 projections is below
   ``add_threshold`` times that with j (``_check_add_projection``);
3. updates n_data ← λ n_data + 1 and the forgetting factors λ ← τ λ + (1 − τ) λ_final;
4. returns the trust-weighted mean prediction of the updated RFs and asks the caller to
   create an RF at x (:data:`CREATE`; copying the metric of the closest trustworthy RF
   when its activation exceeds w_gen / 10) when no activation exceeds ``w_gen``, or to
   prune (:data:`PRUNE`) the wider of the two most active RFs when both exceed
   ``w_prune`` (:data:`KEEP` otherwise). Creation and pruning are decided on the
   activations before the update.

State storage: the RFs of one output are the rows of a single ``(capacity, n_state)``
array; named fields are column slices of it (:func:`layout`, :func:`views`); the kernels
find field f of a row at column ``offs[f]`` (:func:`field_offsets`). The layout is an
in-memory detail: model files store the named fields (``LWPR.to_state``).

Computation: one update works on arrays of a few elements, where numpy's per-call
overhead (~0.5 µs a call, some 250 calls an update) would dominate, so the loops over
the RFs and over each RF's projections are compiled and work in place on the rows.
Creating an RF, growing the array and pruning — rare events — are done by the caller in
Python (:func:`new_row` builds a new RF's row). :func:`predict_output` loops over query
points and RFs and evaluates the local models of the active, trustworthy RFs only.

The module is longer than the ~500 lines of the others: the compiled functions are the
steps of one update, calling each other, and stay together in the order listed above.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["W_UPDATE", "INIT_S2", "GROUPS", "FIELDS", "PARAMS_KERNEL", "KEEP", "CREATE", "PRUNE", "layout",
           "field_offsets", "views", "new_row", "input_moments", "update_output", "predict_output"]

W_UPDATE = 0.001  # activation above which an RF is updated (lwpr_aux_update_one)
INIT_S2 = 1e-10


GROUPS = (
    ("scalar", (), ("beta0", "sum_e2", "SSp", "trust", "nreg")),
    ("vec", ("n",), ("c", "mean_x", "var_x")),
    ("mat", ("n", "n"), ("M", "D", "alpha", "b", "hm")),
    ("proj", ("p",), ("beta", "SSs2", "SSY", "sum_w", "H", "r", "sum_ecv2", "n_data", "lam", "s")),
    ("projvec", ("p", "n"), ("SXY", "SSX", "U", "P")),
)


# Every field in the order of GROUPS; the compiled kernels find field f of an RF at
# column offs[f] of its row (offs from field_offsets).
FIELDS = tuple(name for _, _, names in GROUPS for name in names)
(_BETA0, _SUM_E2, _SSP, _TRUST, _NREG, _C, _MEAN_X, _VAR_X, _M, _D, _ALPHA, _B, _HM,
 _BETA, _SSS2, _SSY, _SUM_W, _H, _R, _SUM_ECV2, _N_DATA, _LAM, _S, _SXY, _SSX, _U, _P) = range(len(FIELDS))

# the float parameters the kernels read, in this order (``LWPR`` builds the array at set-up)
PARAMS_KERNEL = ("penalty", "meta_rate", "tau_lambda", "lam_f", "add_threshold", "init_lambda", "w_gen", "w_prune",
                 "guard_metric")
(_P_PENALTY, _P_META_RATE, _P_TAU, _P_LAM_F, _P_ADD, _P_INIT_LAM, _P_W_GEN, _P_W_PRUNE,
 _P_GUARD) = range(len(PARAMS_KERNEL))

# what update_output asks the caller to do after an update
KEEP, CREATE, PRUNE = 0, 1, 2


def layout(n):
    """Packed RF state for n inputs (n PLS projections at most).

    Returns ``(groups, n_state)``: for each group of same-shaped fields its column
    range, shape and field names; one reshape per group gives views of all its fields.
    """
    sizes = {"n": n, "p": n}
    groups, off = [], 0
    for _, shape, names in GROUPS:
        shp = tuple(sizes[s] for s in shape)
        size = len(names) * (int(np.prod(shp)) if shp else 1)
        groups.append((off, off + size, shp, names))
        off += size
    return groups, off


def field_offsets(groups):
    """First column of every field of :data:`FIELDS` in a packed row (``groups`` from
    :func:`layout`), int64 array."""
    offs = []
    for a, _, shp, names in groups:
        size = int(np.prod(shp)) if shp else 1
        offs.extend(a + i * size for i in range(len(names)))
    return np.array(offs, dtype=np.int64)


def views(block, groups):
    """Named views into a (k, n_state) block (``groups`` from :func:`layout`); writes go to
    the block. Field f of shape ``shape`` is a (k,) + shape view."""
    k = block.shape[0]
    out = {}
    for a, b, shp, names in groups:
        g = block[:, a:b].reshape((k, len(names)) + shp)
        for i, name in enumerate(names):
            out[name] = g[:, i]
    return out


def new_row(groups, n_state, c, M, D, alpha, beta0, nreg, init_lambda, tri):
    """The packed row (n_state,) of a new RF centred at c with metric M, D = MᵀM, rates
    alpha (n, n), β₀ = beta0 and ``nreg`` projections (``groups`` from :func:`layout`;
    ``tri`` the mask of the adapted entries of M). Its PLS statistics are empty, its
    projection directions and loadings the first unit vectors."""
    row = np.zeros((1, n_state))
    v = views(row, groups)
    used = np.arange(len(c)) < nreg
    v["c"][0] = c
    v["M"][0] = M
    v["D"][0] = D
    v["alpha"][0] = alpha
    v["b"][0] = np.log(alpha + 1e-10) * tri
    v["beta0"][0] = beta0
    v["nreg"][0] = nreg
    v["SSs2"][0] = np.where(used, INIT_S2, 1.0)  # 1 for projections not in use (keeps divisions finite)
    v["lam"][0] = np.where(used, init_lambda, 1.0)
    v["sum_w"][0] = np.where(used, 1e-10, 0.0)
    v["n_data"][0] = np.where(used, 1e-10, 0.0)
    v["U"][0] = np.diag(used.astype(float))
    v["P"][0] = np.diag(used.astype(float))
    return row[0]


# ------------------------------------------------------------------ compiled update
@numba.njit(cache=True, inline="always")
def _vec(row, offs, f, m):
    """Field f of an RF's row as an (m,) view."""
    a = offs[f]
    return row[a:a + m]


@numba.njit(cache=True, inline="always")
def _mat(row, offs, f, n):
    """Field f of an RF's row as an (n, n) view (row-major)."""
    a = offs[f]
    return row[a:a + n * n].reshape((n, n))


@numba.njit(cache=True)
def _activation(q, bisquare):
    """Kernel w(q) at q = (x − c)ᵀ D (x − c), and its derivatives dw/dq, d²w/dq²."""
    if bisquare:
        t = 1.0 - 0.25 * q
        if t > 0.0:
            return t * t, -0.5 * t, 0.125
        return 0.0, 0.0, 0.0
    w = math.exp(-0.5 * q)
    return w, -0.5 * w, 0.25 * w


@numba.njit(cache=True)
def input_moments(mean_x, var_x, x, norm_in, n_seen):
    """Running mean and variance of the raw inputs (in place); returns x / norm_in."""
    n = x.shape[0]
    xn = np.empty(n)
    for i in range(n):
        # (mean · n + x) / (n + 1), and the same for the squared deviation
        m = (mean_x[i] * n_seen + x[i]) / (n_seen + 1)
        mean_x[i] = m
        d = x[i] - m
        var_x[i] = (var_x[i] * n_seen + d * d) / (n_seen + 1)
        xn[i] = x[i] / norm_in[i]
    return xn


@numba.njit(cache=True)
def _update_regression(row, offs, nreg, x, y, w, xres, s_old, e_cv, ytarget, xr):
    """Weighted means and the PLS statistics of the used projections of one RF
    (``lwpr_aux_update_means``, ``lwpr_aux_update_regression``).

    Fills ``xres[j]``, the input residual seen by projection j, the projections
    ``s_old`` with the old directions, the cumulative residuals ``e_cv`` and the
    regression targets ``ytarget`` (``xr`` is a work vector); stores the new
    projections s (with the new directions) in the row. Returns y − ȳ.
    Projections j ≥ nreg are not in use: their statistics are zero and stay so.
    """
    n = x.shape[0]
    lam = _vec(row, offs, _LAM, n)
    sum_w = _vec(row, offs, _SUM_W, n)
    mean_x = _vec(row, offs, _MEAN_X, n)
    var_x = _vec(row, offs, _VAR_X, n)
    # weighted means, written as x̄ += (w / (λW + w)) (x − x̄)
    a = w / (sum_w[0] * lam[0] + w)
    for i in range(n):
        mean_x[i] += a * (x[i] - mean_x[i])
        xmz = x[i] - mean_x[i]
        xres[0, i] = xmz
        var_x[i] = var_x[i] * (1.0 - a) + a * xmz * xmz
    ob = offs[_BETA0]
    row[ob] += a * (y - row[ob])
    ymz = y - row[ob]
    U = _mat(row, offs, _U, n)
    P = _mat(row, offs, _P, n)
    SXY = _mat(row, offs, _SXY, n)
    SSX = _mat(row, offs, _SSX, n)
    beta = _vec(row, offs, _BETA, n)
    SSs2 = _vec(row, offs, _SSS2, n)
    SSY = _vec(row, offs, _SSY, n)
    # projections of the centred input with the old directions, and their residuals
    for j in range(nreg):
        sj = 0.0
        for i in range(n):
            sj += U[j, i] * xres[j, i]
        s_old[j] = sj
        if j + 1 < nreg:
            for i in range(n):
                xres[j + 1, i] = xres[j, i] - P[j, i] * sj
    e = ymz
    for j in range(nreg):
        ytarget[j] = e  # projection j regresses the residual of projections < j
        e -= beta[j] * s_old[j]
        e_cv[j] = e
    ssp = 0.0
    for j in range(nreg):
        lj = lam[j]
        ws = w * s_old[j]
        SSs2[j] = SSs2[j] * lj + s_old[j] * ws
        SSY[j] = SSY[j] * lj + ytarget[j] * ws
        sum_w[j] = sum_w[j] * lj + w
        f = 0.9 + 0.1 * lj
        wy = w * ytarget[j]
        nrm2 = 0.0
        for i in range(n):
            SXY[j, i] = SXY[j, i] * f + wy * xres[j, i]
            nrm2 += SXY[j, i] * SXY[j, i]
        if nrm2 > 1e-24:  # u_j = SXY_j / ‖SXY_j‖
            nrm = math.sqrt(nrm2)
            for i in range(n):
                U[j, i] = SXY[j, i] / nrm
        inv_s2 = 1.0 / SSs2[j]
        for i in range(n):
            SSX[j, i] = SSX[j, i] * lj + ws * xres[j, i]
            P[j, i] = SSX[j, i] * inv_s2
        beta[j] = SSY[j] * inv_s2
        ssp += ws * ws * inv_s2
    op = offs[_SSP]
    row[op] = row[op] * lam[nreg - 1] + ssp
    # projections with the new directions
    s = _vec(row, offs, _S, n)
    for i in range(n):
        xr[i] = xres[0, i]
    for j in range(nreg):
        sj = 0.0
        for i in range(n):
            sj += U[j, i] * xr[i]
        s[j] = sj
        for i in range(n):
            xr[i] -= P[j, i] * sj
    return ymz


@numba.njit(cache=True)
def _meta_step(b, hm, tm, dJdM, ddJdMdM, meta_rate):
    """Incremental delta-bar-delta step of one metric entry's learning rate α = exp(b)
    (Sutton 1992; the meta part of ``lwpr_aux_update_distance_metric``).

    Returns the new b, α and trace h, and the metric step α t ∂J/∂M.
    """
    aux = meta_rate * tm * dJdM * hm
    if aux < -0.1:
        aux = -0.1
    if aux > 0.1:
        aux = 0.1
    b = b - aux
    if b < -10.0:
        b = -10.0
    if b > 10.0:
        b = 10.0
    alpha = math.exp(b)
    # h ← h max(1 − α t ∂²J/∂M², 0) − α t ∂J/∂M
    q = 1.0 - alpha * ddJdMdM * tm
    if q < 0.0:
        q = 0.0
    step = alpha * tm * dJdM
    return b, alpha, hm * q - step, step


@numba.njit(cache=True)
def _update_distance_metric(row, offs, nreg, w, dwdq, ddwdqdq, dx, Mdx, e, e_cv, E, tri, diag, meta, prm,
                            Ps, Pse, delta):
    """Gradient step of the distance metric M on the leave-one-out cost, with meta
    learning of its rates (``lwpr_aux_update_distance_metric``); the RF has derivOk.

    ``e`` is the RF's prediction error, ``e_cv`` and ``E`` the leave-one-out residual
    and its weighted sum of the projections in use; ``Ps``, ``Pse`` and ``delta`` are
    work arrays. With ``diag`` only the diagonal of M is adapted, else the entries
    where ``tri`` is non-zero (the upper triangle).
    """
    n = dx.shape[0]
    lam = _vec(row, offs, _LAM, n)
    n_data = _vec(row, offs, _N_DATA, n)
    s = _vec(row, offs, _S, n)
    SSs2 = _vec(row, offs, _SSS2, n)
    H = _vec(row, offs, _H, n)
    r = _vec(row, offs, _R, n)
    M = _mat(row, offs, _M, n)
    D = _mat(row, offs, _D, n)
    alpha = _mat(row, offs, _ALPHA, n)
    bm = _mat(row, offs, _B, n)
    hm = _mat(row, offs, _HM, n)
    penalty, meta_rate = prm[_P_PENALTY], prm[_P_META_RATE]
    guard = prm[_P_GUARD] != 0.0
    dlam = 1.0 - lam[0]
    hs = 0.0
    for j in range(nreg):
        # derivOk per projection: the library's test on its amount of data
        Ps[j] = s[j] / SSs2[j] if n_data[j] * dlam > 0.1 else 0.0
        Pse[j] = e * Ps[j]
        hs += Ps[j] * s[j]
    h = w * hs
    invW = 1.0 / row[offs[_SUM_W]]
    # the library's transient multiplier min(1, (Σ w e² / Σ w e_cv²)⁴) damps the early steps
    tm = row[offs[_SUM_E2]] / (E + 1e-10)
    tm *= tm
    tm *= tm
    if tm > 1.0:
        tm = 1.0
    e_cv2 = e_cv * e_cv
    acc = 0.0
    for j in range(nreg):
        acc += Pse[j] * H[j] + Ps[j] * Ps[j] * r[j]
    dJ1dw = (e_cv2 - E * invW - 2.0 * acc) * invW
    wW = w * invW
    ddJ1dwdw = 0.0
    if meta:
        sPse = 0.0
        for j in range(nreg):
            sPse += s[j] * Pse[j]
        acc = 0.0
        for j in range(nreg):
            acc += (Pse[j] * invW + Ps[j] * sPse) * H[j]
        ddJ1dwdw = (2.0 * (e * e * h / w - e_cv2 * invW) + E * invW * invW + 4.0 * acc) * invW
    n_red = 0
    # a step larger than 0.1 maxM (the largest |M_ij| before the step) is skipped and its
    # rate halved; with ``guard`` a diagonal entry's step is also bounded by 0.1 |M_ii|
    maxM = 0.0
    if diag:
        # M and D diagonal: every matrix quantity reduces to its diagonal
        for i in range(n):
            maxM = max(maxM, abs(M[i, i]))
        pen = 4.0 * penalty / n
        cw = wW * pen
        for i in range(n):
            dqdM = 2.0 * Mdx[i] * dx[i]
            dwdM = dqdM * dwdq
            dJdM = cw * M[i, i] * D[i, i] + dwdM * dJ1dw
            if meta:
                ddwdMdM = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * dx[i] * dx[i]
                ddJ2dMdM = pen * (D[i, i] + 2.0 * M[i, i] * M[i, i])
                ddJdMdM = wW * ddJ2dMdM + ddwdMdM * dJ1dw + dwdM * dwdM * ddJ1dwdw
                bm[i, i], alpha[i, i], hm[i, i], delta[i, i] = _meta_step(bm[i, i], hm[i, i], tm, dJdM, ddJdMdM,
                                                                        meta_rate)
            else:
                delta[i, i] = alpha[i, i] * tm * dJdM
        for i in range(n):
            if delta[i, i] > 0.1 * (abs(M[i, i]) if guard else maxM):  # too large: halve the rate, skip
                alpha[i, i] = 0.5 * alpha[i, i]
                n_red += 1
            else:
                M[i, i] -= delta[i, i]
            D[i, i] = M[i, i] * M[i, i]
    else:
        for i in range(n):
            for j in range(n):
                maxM = max(maxM, abs(M[i, j]))
        pen = penalty / n
        cw = wW * 4.0 * pen
        for i in range(n):
            for j in range(n):
                if tri[i, j] == 0.0:
                    continue
                dqdM = 2.0 * Mdx[i] * dx[j]
                dwdM = dqdM * dwdq
                MD = 0.0
                for k in range(n):
                    MD += M[i, k] * D[k, j]
                dJdM = cw * MD + dwdM * dJ1dw
                if meta:
                    ddwdMdM = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * (dx[j] * dx[j])
                    msq = 0.0
                    for k in range(n):
                        msq += M[i, k] * M[i, k]
                    ddJ2dMdM = 4.0 * pen * (D[j, j] + msq + M[i, j] * M[i, j])
                    ddJdMdM = wW * ddJ2dMdM + ddwdMdM * dJ1dw + dwdM * dwdM * ddJ1dwdw
                    bm[i, j], alpha[i, j], hm[i, j], delta[i, j] = _meta_step(bm[i, j], hm[i, j], tm, dJdM,
                                                                            ddJdMdM, meta_rate)
                else:
                    delta[i, j] = alpha[i, j] * tm * dJdM
        for i in range(n):
            for j in range(n):
                if tri[i, j] == 0.0:
                    continue
                if delta[i, j] > 0.1 * (abs(M[i, j]) if guard and i == j else maxM):  # halve the rate, skip
                    alpha[i, j] = 0.5 * alpha[i, j]
                    n_red += 1
                else:
                    M[i, j] -= delta[i, j]
        for i in range(n):  # D = MᵀM
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += M[k, i] * M[k, j]
                D[i, j] = acc
    # the second-order statistics H, r of the projections with derivOk
    g = tm / (1.0 - h)
    wge = w * g * e_cv
    wwg = w * w * e_cv2 * g
    for j in range(nreg):
        if n_data[j] * dlam > 0.1:
            H[j] = H[j] * lam[j] + wge * s[j]
            r[j] = r[j] * lam[j] + wwg * (s[j] * s[j])
    return n_red


@numba.njit(cache=True)
def _check_add_projection(row, offs, n, nreg, add_threshold, init_lambda):
    """Add a PLS projection when the leave-one-out MSE with ``nreg`` projections is below
    ``add_threshold`` times that with ``nreg − 1`` (``lwpr_aux_check_add_projection``).

    Returns the number of projections in use.
    """
    if nreg < 2 or nreg >= n:
        return nreg
    sum_w = _vec(row, offs, _SUM_W, n)
    sum_ecv2 = _vec(row, offs, _SUM_ECV2, n)
    n_data = _vec(row, offs, _N_DATA, n)
    lam = _vec(row, offs, _LAM, n)
    j1, j2 = nreg - 1, nreg - 2
    mse1 = sum_ecv2[j1] / sum_w[j1] + 1e-10
    mse2 = sum_ecv2[j2] / sum_w[j2] + 1e-10
    if not (mse1 < add_threshold * mse2 and n_data[j1] > 0.99 * n_data[0] and n_data[j1] * (1.0 - lam[j1]) > 0.5):
        return nreg
    j = nreg
    for f in (_SXY, _SSX, _U, _P):
        a = offs[f] + j * n
        row[a:a + n] = 0.0
    for f in (_BETA, _SSY, _H, _R, _SUM_ECV2, _N_DATA, _S):
        row[offs[f] + j] = 0.0
    row[offs[_SSS2] + j] = INIT_S2
    row[offs[_U] + j * n + j] = 1.0
    row[offs[_P] + j * n + j] = 1.0
    sum_w[j] = 1e-10
    lam[j] = init_lambda
    row[offs[_NREG]] = j + 1
    row[offs[_SSP]] = 0.0
    return j + 1


@numba.njit(cache=True)
def _update_rf(row, offs, x, y, w, dwdq, ddwdqdq, dx, Mdx, tri, diag, update_D, meta, prm, work):
    """Update one RF (its packed row, in place) with the sample (x, y) at activation w
    (``lwpr_aux_update_one``).

    Returns the RF's prediction at x (with the updated model), its trust flag and
    the number of metric learning rates it halved. ``work`` is a (2n + 6, n) buffer.
    """
    n = x.shape[0]
    nreg = int(row[offs[_NREG]])
    lam = _vec(row, offs, _LAM, n)
    n_data = _vec(row, offs, _N_DATA, n)
    xres, delta, vecs = work[:n], work[n:2 * n], work[2 * n:]
    s_old, e_cv, ytarget, xr, Ps, Pse = vecs[0], vecs[1], vecs[2], vecs[3], vecs[4], vecs[5]
    ymz = _update_regression(row, offs, nreg, x, y, w, xres, s_old, e_cv, ytarget, xr)
    # prediction of the projections whose statistics can be trusted
    n_eff = nreg - (1 if n_data[nreg - 1] <= 2.0 * n else 0)
    beta = _vec(row, offs, _BETA, n)
    s = _vec(row, offs, _S, n)
    ypred = 0.0
    for j in range(n_eff):
        ypred += beta[j] * s[j]
    i_r = max(n_eff - 1, 0)
    e = ymz - ypred
    derivok = n_data[0] * (1.0 - lam[0]) > 0.1
    sum_ecv2 = _vec(row, offs, _SUM_ECV2, n)
    if derivok:
        oe = offs[_SUM_E2]
        row[oe] = row[oe] * lam[nreg - 1] + w * e * e
        for j in range(nreg):
            sum_ecv2[j] = sum_ecv2[j] * lam[j] + w * e_cv[j] * e_cv[j]
    yp = ypred + row[offs[_BETA0]]
    ot = offs[_TRUST]
    if row[ot] == 0.0 and n_data[0] > 2.0 * n:
        row[ot] = 1.0
    n_red = 0
    if update_D and derivok:  # without derivOk the metric is left untouched, as in the library
        n_red = _update_distance_metric(row, offs, nreg, w, dwdq, ddwdqdq, dx, Mdx, e, e_cv[i_r], sum_ecv2[i_r],
                                        tri, diag, meta, prm, Ps, Pse, delta)
    nreg = _check_add_projection(row, offs, n, nreg, prm[_P_ADD], prm[_P_INIT_LAM])
    # forgetting: n_data ← λ n_data + 1, λ ← τ λ + (1 − τ) λ_final
    tau, lam_f = prm[_P_TAU], prm[_P_LAM_F]
    for j in range(nreg):
        n_data[j] = n_data[j] * lam[j] + 1.0
        lam[j] = lam[j] * tau + lam_f
    return yp, row[ot], n_red


@numba.njit(cache=True)
def update_output(st, R, offs, x, y, tri, diag, bisquare, update_D, meta, prm):
    """Update the R receptive fields of one output (rows of ``st``, in place) with (x, y).

    Returns the prediction at x of the updated RFs (0 where none is trusted and
    active), what the caller must do next — ``KEEP``, ``CREATE`` an RF (with the
    metric of the RF ``index``, or the initial metric where ``index`` is −1) or
    ``PRUNE`` the RF ``index`` — and the number of learning rates halved.
    Creation and pruning are decided on the activations before the update.
    """
    n = x.shape[0]
    dx = np.empty(n)
    Mdx = np.empty(n)
    w_all = np.empty(R)
    work = np.empty((2 * n + 6, n))
    oc, om = offs[_C], offs[_M]
    sw = 0.0
    swy = 0.0
    n_red = 0
    for r in range(R):
        row = st[r]
        for i in range(n):
            dx[i] = x[i] - row[oc + i]
        if diag:
            for i in range(n):
                Mdx[i] = row[om + i * (n + 1)] * dx[i]
        else:
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += row[om + i * n + j] * dx[j]
                Mdx[i] = acc
        q = 0.0
        for i in range(n):
            q += Mdx[i] * Mdx[i]
        w, dwdq, ddwdqdq = _activation(q, bisquare)
        w_all[r] = w
        if w > W_UPDATE:
            yp_r, trust, nr = _update_rf(row, offs, x, y, w, dwdq, ddwdqdq, dx, Mdx, tri, diag, update_D, meta, prm,
                                         work)
            n_red += nr
            wt = w * trust
            sw += wt
            swy += wt * yp_r
    yp = swy / sw if sw > 0.0 else 0.0
    i_max = 0
    for r in range(1, R):
        if w_all[r] > w_all[i_max]:
            i_max = r
    w_max = w_all[i_max]
    w_gen, w_prune = prm[_P_W_GEN], prm[_P_W_PRUNE]
    if w_max <= w_gen:
        trusted = st[i_max, offs[_TRUST]] > 0.0
        return yp, CREATE, (i_max if w_max > 0.1 * w_gen and trusted else -1), n_red
    if R >= 2 and w_prune < 1.0:  # activations never exceed 1 (both kernels)
        i_sec = -1
        for r in range(R):
            if r != i_max and (i_sec < 0 or w_all[r] > w_all[i_sec]):
                i_sec = r
        if w_all[i_sec] > w_prune:
            od = offs[_D]
            tr_max = 0.0
            tr_sec = 0.0
            for i in range(n):
                tr_max += st[i_max, od + i * (n + 1)]
                tr_sec += st[i_sec, od + i * (n + 1)]
            return yp, PRUNE, (i_max if tr_max < tr_sec else i_sec), n_red
    return yp, KEEP, -1, n_red


@numba.njit(cache=True)
def predict_output(st, R, offs, X, cutoff, bisquare, return_std):
    """Predictions of one output's R receptive fields at the rows of X (normalised units)
    (``lwpr_predict``): the weighted mean ``y (N,)``, its confidence bound ``sd (N,)``
    (``inf`` where no trustworthy RF is active above ``cutoff``; zeros unless
    ``return_std``) and the largest activation ``w_max (N,)``."""
    N, n = X.shape
    y = np.zeros(N)
    sd = np.zeros(N)
    w_max = np.zeros(N)
    xc = np.empty(n)
    oc, om, omx = offs[_C], offs[_M], offs[_MEAN_X]
    ou, op, ob, oss = offs[_U], offs[_P], offs[_BETA], offs[_SSS2]
    for k in range(N):
        sw = 0.0
        swy = 0.0
        sws = 0.0  # Σ w σ²
        swyy = 0.0
        wm = 0.0
        for r in range(R):
            row = st[r]
            q = 0.0
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += row[om + i * n + j] * (X[k, j] - row[oc + j])
                q += acc * acc
            w = _activation(q, bisquare)[0]
            wm = max(wm, w)
            if not (w > cutoff and row[offs[_TRUST]] > 0.0):
                continue
            # the local PLS model, with the projections whose statistics can be trusted
            nreg = int(row[offs[_NREG]])
            n_eff = nreg - (1 if row[offs[_N_DATA] + nreg - 1] <= 2.0 * n else 0)
            yp = row[offs[_BETA0]]
            ss2 = 0.0
            for i in range(n):
                xc[i] = X[k, i] - row[omx + i]
            for j in range(n_eff):
                sj = 0.0
                for i in range(n):
                    sj += row[ou + j * n + i] * xc[i]
                yp += sj * row[ob + j]
                ss2 += sj * sj * (1.0 / row[oss + j])
                for i in range(n):
                    xc[i] -= row[op + j * n + i] * sj
            sw += w
            swy += w * yp
            if return_std:
                i_g = max(n_eff - 1, 0)
                gamma = row[offs[_SUM_ECV2] + i_g] / (row[offs[_SUM_W] + i_g] - row[offs[_SSP]])
                sws += w * (gamma * (1.0 + w * ss2))
                swyy += w * (yp * yp)
        w_max[k] = wm
        if sw > 0.0:
            y[k] = swy / sw
            if return_std:
                sd[k] = math.sqrt(abs(sws + swyy - swy * y[k])) / sw
        elif return_std:
            sd[k] = np.inf
    return y, sd, w_max
