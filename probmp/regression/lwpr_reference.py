"""A readable numpy reference of the LWPR update and prediction, with named fields.

This module states the algorithm that the compiled kernels of
:mod:`probmp.regression._lwpr_kernels` run (the default path of
:class:`probmp.regression.lwpr.LWPR`): the same steps in the same order, the same
safety heuristics, written with one dataclass per receptive field and array
expressions instead of loops over packed rows. It is meant to be read against
Vijayakumar, D'Souza & Schaal, "Incremental online learning in high dimensions",
Neural Computation 17 (2005) (incremental locally weighted PLS; the stochastic
leave-one-out cost of the distance metric and its second-order meta learning) and the
kernel module's docstring. The tests check that both give the same models on random
streams; it is far slower and is not used by the library.

Notation (paper -> field of :class:`ReceptiveField`): centre c -> ``c``; distance metric
D = MᵀM -> ``D``, ``M``; learning rates α = exp(b) of M -> ``alpha``, ``b``; meta traces
h -> ``hm``; weighted means x₀, β₀ -> ``mean_x``, ``beta0``; projections u_j -> rows of
``U``; loadings p_j -> rows of ``P``; regressions β_j -> ``beta``; sufficient statistics
of projection j: W_j -> ``sum_w``, Σ w s² -> ``SSs2``, Σ w s z -> ``SSY``, Σ w z x_res ->
``SXY``, Σ w s x_res -> ``SSX``; the error sums Σ w e² -> ``sum_e2``, Σ w e_cv,j² ->
``sum_ecv2``; the gradient traces H, R -> ``H``, ``r``; the effective number of data ->
``n_data``; forgetting factors λ_j -> ``lam``; r = number of projections in use ->
``nreg``. Projections j >= nreg are not in use. The fields hold normalised units
(inputs divided by ``norm_in``, outputs by ``norm_out``); :func:`update` and
:func:`predict` take and return raw units.

The safety heuristics of the library, kept here as in the kernels: RFs are updated only
above activation 0.001; the error sums and the metric wait for enough data (derivOk);
the metric's early steps are damped by the transient multiplier; a metric step above
10% of the largest |M_ij| is skipped and its rate halved; meta-learning steps of the
log rates are clipped to ±0.1 and the log rates to ±10; the last projection predicts
only after 2n data; an RF is trusted after 2n data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from probmp.validation import MAX_ELEMENTS, check_array, check_int, check_positive

__all__ = ["ReceptiveField", "ReferenceLWPR", "new_model", "update", "predict"]

W_UPDATE = 0.001  # an RF is updated when its activation exceeds this
INIT_S2 = 1e-10  # initial Σ w s² of a new projection


@dataclass
class ReceptiveField:
    """One receptive field for n (normalised) inputs; vectors over projections have n
    slots, of which the first ``nreg`` are in use."""

    c: np.ndarray  # (n,) centre
    M: np.ndarray  # (n, n) upper-triangular factor of the metric
    D: np.ndarray  # (n, n) distance metric MᵀM
    alpha: np.ndarray  # (n, n) learning rates of M
    b: np.ndarray  # (n, n) log learning rates (meta learning)
    hm: np.ndarray  # (n, n) meta-learning traces
    beta0: float  # weighted mean of y
    nreg: int  # projections in use
    mean_x: np.ndarray  # (n,) weighted mean of x
    var_x: np.ndarray  # (n,) weighted variance of x
    U: np.ndarray  # (n, n) projection directions (rows)
    P: np.ndarray  # (n, n) input loadings (rows)
    beta: np.ndarray  # (n,) regressions on the projections
    SXY: np.ndarray  # (n, n)
    SSX: np.ndarray  # (n, n)
    SSs2: np.ndarray  # (n,)
    SSY: np.ndarray  # (n,)
    sum_w: np.ndarray  # (n,) W_j
    sum_ecv2: np.ndarray  # (n,)
    H: np.ndarray  # (n,)
    r: np.ndarray  # (n,)
    n_data: np.ndarray  # (n,)
    lam: np.ndarray  # (n,) forgetting factors
    s: np.ndarray  # (n,) projections of the last sample, with the updated directions
    sum_e2: float = 0.0
    SSp: float = 0.0  # Σ w² s² / Σ w s², for the confidence bound
    trust: bool = False

    def __post_init__(self):
        # built when an RF is added (not per sample): every array field finite, c 1-D
        self.c = check_array(self.c, "c", ndim=1)
        check_int(self.nreg, "nreg", minimum=1)
        for name in ("M", "D", "alpha", "b", "hm", "mean_x", "var_x", "U", "P", "beta", "SXY", "SSX",
                     "SSY", "sum_w", "H", "r", "n_data", "lam", "s"):
            setattr(self, name, check_array(getattr(self, name), name, min_rows=0))


@dataclass
class ReferenceLWPR:
    """The hyperparameters (already validated; ``init_D`` and ``init_alpha`` (n, n)) and the
    state: receptive fields per output, the running mean and variance of the raw inputs."""

    init_D: np.ndarray
    init_alpha: np.ndarray
    norm_in: np.ndarray
    norm_out: np.ndarray
    w_gen: float = 0.1
    w_prune: float = 1.0
    penalty: float = 1e-6
    meta: bool = False
    meta_rate: float = 250.0
    init_lambda: float = 0.999
    final_lambda: float = 0.99999
    tau_lambda: float = 0.9999
    add_threshold: float = 0.5
    diag_only: bool = True
    update_D: bool = True
    kernel: str = "gaussian"
    cutoff: float = 0.001
    guard_metric: bool = False
    rfs: list = field(default_factory=list)  # rfs[o]: list of ReceptiveField
    mean_x: np.ndarray = None
    var_x: np.ndarray = None
    n_seen: int = 0
    n_pruned: list = field(default_factory=list)

    def __post_init__(self):
        self.init_D = check_array(self.init_D, "init_D", ndim=2)
        n = len(self.init_D)
        if self.init_D.shape != (n, n):
            raise ValueError(f"init_D must be square (n_in, n_in), got {self.init_D.shape}")
        self.init_alpha = check_array(self.init_alpha, "init_alpha", shape=(n, n), positive=True)
        self.norm_in = check_array(self.norm_in, "norm_in", shape=(n,), positive=True)
        self.norm_out = check_array(self.norm_out, "norm_out", ndim=1, positive=True)
        for name in ("w_gen", "w_prune", "meta_rate", "init_lambda", "final_lambda", "tau_lambda", "add_threshold", "cutoff"):
            check_positive(getattr(self, name), name)
        check_positive(self.penalty, "penalty", strict=False)
        if self.kernel not in ("gaussian", "bisquare"):
            raise ValueError(f"kernel must be 'gaussian' or 'bisquare', got {self.kernel!r}")

    @property
    def mask(self) -> np.ndarray:
        """The entries of M that are adapted: the diagonal, or the upper triangle."""
        n = len(self.norm_in)
        return np.eye(n, dtype=bool) if self.diag_only else np.triu(np.ones((n, n), dtype=bool))


def new_model(n_in, n_out, init_D=25.0, init_alpha=50.0, norm_in=None, norm_out=None, **hyper) -> ReferenceLWPR:
    """An empty model with the hyperparameters of :class:`probmp.regression.lwpr.LWPR`
    (``init_D`` a scalar, a diagonal or a matrix; ``init_alpha`` a scalar or a matrix)."""
    n_in = check_int(n_in, "n_in", minimum=1, maximum=int(MAX_ELEMENTS ** 0.5))
    n_out = check_int(n_out, "n_out", minimum=1, maximum=MAX_ELEMENTS // n_in)
    D = check_array(init_D, "init_D")
    D = np.eye(n_in) * D if D.ndim == 0 else (np.diag(D) if D.ndim == 1 else D)
    alpha = check_array(init_alpha, "init_alpha")
    alpha = np.full((n_in, n_in), float(alpha)) if alpha.ndim == 0 else alpha
    model = ReferenceLWPR(init_D=D, init_alpha=alpha,
                          norm_in=np.ones(n_in) if norm_in is None else np.asarray(norm_in, dtype=float),
                          norm_out=np.ones(n_out) if norm_out is None else np.asarray(norm_out, dtype=float), **hyper)
    model.rfs = [[] for _ in range(n_out)]
    model.n_pruned = [0] * n_out
    model.mean_x, model.var_x = np.zeros(n_in), np.zeros(n_in)
    return model


def activation(q, kernel):
    """Kernel w(q) at q = (x − c)ᵀ D (x − c), and dw/dq, d²w/dq²."""
    if kernel == "bisquare":
        t = 1.0 - 0.25 * q
        return (t * t, -0.5 * t, 0.125) if t > 0.0 else (0.0, 0.0, 0.0)
    w = math.exp(-0.5 * q)
    return w, -0.5 * w, 0.25 * w


def new_rf(model, x, y, template=None) -> ReceptiveField:
    """An RF centred at x; metric, rates, number of projections and β₀ from ``template``
    (an RF), or the initial metric and β₀ = y."""
    n = len(x)
    mask = model.mask
    if template is None:
        nreg = 2 if n > 1 else 1
        M = np.linalg.cholesky(model.init_D).T
        D, alpha, beta0 = model.init_D.copy(), model.init_alpha * mask, float(y)
    else:
        nreg, M, D, alpha, beta0 = template.nreg, template.M.copy(), template.D.copy(), template.alpha.copy(), \
            template.beta0
    used = np.arange(n) < nreg
    eye_used = np.diag(used.astype(float))
    return ReceptiveField(
        c=x.copy(), M=M, D=D, alpha=alpha, b=np.log(alpha + 1e-10) * mask, hm=np.zeros((n, n)), beta0=beta0,
        nreg=nreg, mean_x=np.zeros(n), var_x=np.zeros(n), U=eye_used.copy(), P=eye_used.copy(), beta=np.zeros(n),
        SXY=np.zeros((n, n)), SSX=np.zeros((n, n)),
        SSs2=np.where(used, INIT_S2, 1.0),  # 1 in unused slots keeps divisions finite
        SSY=np.zeros(n), sum_w=np.where(used, 1e-10, 0.0), sum_ecv2=np.zeros(n), H=np.zeros(n), r=np.zeros(n),
        n_data=np.where(used, 1e-10, 0.0), lam=np.where(used, model.init_lambda, 1.0), s=np.zeros(n))


def update_regression(rf, x, y, w):
    """Weighted means and the PLS statistics of the projections in use (incremental
    locally weighted PLS). Returns y − β₀, the leave-one-out residuals e_cv (nreg,)."""
    k = rf.nreg
    lam = rf.lam[:k]
    a = w / (rf.sum_w[0] * rf.lam[0] + w)  # x₀ ← (λW x₀ + w x) / (λW + w)
    rf.mean_x += a * (x - rf.mean_x)
    xmz = x - rf.mean_x
    rf.var_x = rf.var_x * (1.0 - a) + a * xmz * xmz
    rf.beta0 += a * (y - rf.beta0)
    ymz = y - rf.beta0
    # the residual input seen by projection j, its projection with the old direction
    xres = np.zeros((k, len(x)))
    s_old = np.zeros(k)
    xres[0] = xmz
    for j in range(k):
        s_old[j] = np.sum(rf.U[j] * xres[j])
        if j + 1 < k:
            xres[j + 1] = xres[j] - rf.P[j] * s_old[j]
    # projection j regresses the residual of projections < j; e_cv,j is what is left after j
    ytarget = np.zeros(k)
    e_cv = np.zeros(k)
    e = ymz
    for j in range(k):
        ytarget[j] = e
        e -= rf.beta[j] * s_old[j]
        e_cv[j] = e
    ws = w * s_old
    rf.SSs2[:k] = rf.SSs2[:k] * lam + s_old * ws
    rf.SSY[:k] = rf.SSY[:k] * lam + ytarget * ws
    rf.sum_w[:k] = rf.sum_w[:k] * lam + w
    rf.SXY[:k] = rf.SXY[:k] * (0.9 + 0.1 * lam)[:, None] + (w * ytarget)[:, None] * xres  # slower forgetting
    norm2 = np.sum(rf.SXY[:k] ** 2, axis=1)
    ok = norm2 > 1e-24
    rf.U[:k][ok] = rf.SXY[:k][ok] / np.sqrt(norm2[ok])[:, None]  # u_j = SXY_j / ‖SXY_j‖
    rf.SSX[:k] = rf.SSX[:k] * lam[:, None] + ws[:, None] * xres
    rf.P[:k] = rf.SSX[:k] * (1.0 / rf.SSs2[:k])[:, None]
    rf.beta[:k] = rf.SSY[:k] * (1.0 / rf.SSs2[:k])
    rf.SSp = rf.SSp * lam[k - 1] + np.sum(ws * ws * (1.0 / rf.SSs2[:k]))
    # the projections of x with the new directions
    xr = xmz.copy()
    for j in range(k):
        rf.s[j] = np.sum(rf.U[j] * xr)
        xr = xr - rf.P[j] * rf.s[j]
    return ymz, e_cv


def meta_step(b, hm, tm, dJdM, ddJdMdM, meta_rate):
    """Incremental delta-bar-delta (Sutton 1992) on the log rates b: returns b, α, h and the
    step α t ∂J/∂M, entrywise."""
    b = np.clip(b - np.clip(meta_rate * tm * dJdM * hm, -0.1, 0.1), -10.0, 10.0)
    alpha = np.exp(b)
    step = alpha * tm * dJdM
    return b, alpha, hm * np.maximum(1.0 - alpha * ddJdMdM * tm, 0.0) - step, step


def update_distance_metric(model, rf, w, dwdq, ddwdqdq, dx, Mdx, e, e_cv, E):
    """Gradient step of M on the leave-one-out cost J = (1/W) Σ w e_cv²/(1 − h)² + (γ/n) Σ D_ij²,
    with meta learning of the rates when ``model.meta``. ``e`` is the RF's prediction error,
    ``e_cv``, ``E`` the leave-one-out residual and its weighted sum of the last trusted
    projection. Returns the number of rates halved."""
    k, n = rf.nreg, len(dx)
    lam, s = rf.lam[:k], rf.s[:k]
    # only projections with enough data (derivOk) enter the gradient
    ok = rf.n_data[:k] * (1.0 - rf.lam[0]) > 0.1
    Ps = np.where(ok, s / rf.SSs2[:k], 0.0)
    Pse = e * Ps
    h = w * np.sum(Ps * s)
    invW = 1.0 / rf.sum_w[0]
    t2 = (rf.sum_e2 / (E + 1e-10)) ** 2
    tm = min(t2 * t2, 1.0)  # the library's transient multiplier min(1, (Σ w e² / Σ w e_cv²)⁴)
    e_cv2 = e_cv * e_cv
    dJ1dw = (e_cv2 - E * invW - 2.0 * np.sum(Pse * rf.H[:k] + Ps * Ps * rf.r[:k])) * invW
    wW = w * invW
    # ∂q/∂M_ij = 2 (M dx)_i dx_j; penalty part ∂J2/∂M = (4γ/n) M D
    dqdM = 2.0 * Mdx[:, None] * dx[None, :]
    dwdM = dqdM * dwdq
    pen = 4.0 * model.penalty / n
    dJdM = wW * pen * (rf.M @ rf.D) + dwdM * dJ1dw
    mask = model.mask
    if model.meta:
        sPse = np.sum(s * Pse)
        ddJ1dwdw = (2.0 * (e * e * h / w - e_cv2 * invW) + E * invW * invW
                    + 4.0 * np.sum((Pse * invW + Ps * sPse) * rf.H[:k])) * invW
        ddwdMdM = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * (dx * dx)[None, :]
        ddJ2dMdM = pen * (np.diag(rf.D)[None, :] + np.sum(rf.M * rf.M, axis=1)[:, None] + rf.M * rf.M)
        ddJdMdM = wW * ddJ2dMdM + ddwdMdM * dJ1dw + dwdM * dwdM * ddJ1dwdw
        b, alpha, hm, delta = meta_step(rf.b, rf.hm, tm, dJdM, ddJdMdM, model.meta_rate)
        rf.b, rf.alpha, rf.hm = np.where(mask, b, rf.b), np.where(mask, alpha, rf.alpha), np.where(mask, hm, rf.hm)
    else:
        delta = rf.alpha * tm * dJdM
    # safety: a step above 10% of the largest |M_ij| (guard_metric: of |M_ii| on the
    # diagonal) is skipped and its rate halved
    bound = np.full((n, n), 0.1 * np.max(np.abs(rf.M[mask])))
    if model.guard_metric:
        bound[np.diag_indices(n)] = 0.1 * np.abs(np.diag(rf.M))
    too_large = mask & (delta > bound)
    rf.alpha = np.where(too_large, 0.5 * rf.alpha, rf.alpha)
    rf.M = np.where(mask & ~too_large, rf.M - delta, rf.M)
    rf.D = rf.M.T @ rf.M
    # the traces H, r of the projections with enough data
    g = tm / (1.0 - h)
    rf.H[:k] = np.where(ok, rf.H[:k] * lam + w * g * e_cv * s, rf.H[:k])
    rf.r[:k] = np.where(ok, rf.r[:k] * lam + w * w * e_cv2 * g * (s * s), rf.r[:k])
    return int(np.sum(too_large))


def check_add_projection(model, rf):
    """Add projection nreg when the leave-one-out MSE with nreg projections is below
    ``add_threshold`` times that with nreg − 1 and the statistics have enough data."""
    k, n = rf.nreg, len(rf.c)
    if k < 2 or k >= n:
        return
    mse = rf.sum_ecv2[[k - 1, k - 2]] / rf.sum_w[[k - 1, k - 2]] + 1e-10
    if not (mse[0] < model.add_threshold * mse[1] and rf.n_data[k - 1] > 0.99 * rf.n_data[0]
            and rf.n_data[k - 1] * (1.0 - rf.lam[k - 1]) > 0.5):
        return
    for name in ("SXY", "SSX", "U", "P", "beta", "SSY", "H", "r", "sum_ecv2", "n_data", "s"):
        getattr(rf, name)[k] = 0.0
    rf.SSs2[k], rf.U[k, k], rf.P[k, k], rf.sum_w[k], rf.lam[k] = INIT_S2, 1.0, 1.0, 1e-10, model.init_lambda
    rf.nreg, rf.SSp = k + 1, 0.0


def update_rf(model, rf, x, y, w, dwdq, ddwdqdq, dx, Mdx):
    """Update one RF with (x, y) at activation w; returns its prediction at x (updated model)
    and the number of metric rates halved."""
    n = len(x)
    ymz, e_cv = update_regression(rf, x, y, w)
    k = rf.nreg
    n_eff = k - (1 if rf.n_data[k - 1] <= 2.0 * n else 0)  # the last projection needs 2n data
    ypred = np.sum(rf.beta[:n_eff] * rf.s[:n_eff])
    e = ymz - ypred
    derivok = rf.n_data[0] * (1.0 - rf.lam[0]) > 0.1  # enough data for the error sums and the metric
    if derivok:
        rf.sum_e2 = rf.sum_e2 * rf.lam[k - 1] + w * e * e
        rf.sum_ecv2[:k] = rf.sum_ecv2[:k] * rf.lam[:k] + w * e_cv * e_cv
    if not rf.trust and rf.n_data[0] > 2.0 * n:
        rf.trust = True
    n_red = 0
    if model.update_D and derivok:
        i = max(n_eff - 1, 0)
        n_red = update_distance_metric(model, rf, w, dwdq, ddwdqdq, dx, Mdx, e, e_cv[i], rf.sum_ecv2[i])
    check_add_projection(model, rf)
    # forgetting: n_data ← λ n_data + 1, λ ← τ λ + (1 − τ) λ_final
    k = rf.nreg
    rf.n_data[:k] = rf.n_data[:k] * rf.lam[:k] + 1.0
    rf.lam[:k] = rf.lam[:k] * model.tau_lambda + model.final_lambda * (1.0 - model.tau_lambda)
    return ypred + rf.beta0, n_red


def update(model, x, y):
    """Learn from one sample x (n_in,), y (n_out,) (raw units); returns the prediction at x
    of the updated RFs (n_out,) (before RFs are created)."""
    x = check_array(x, "x", shape=(len(model.norm_in),))
    y = check_array(y, "y").reshape(-1)
    if len(y) != len(model.rfs):
        raise ValueError(f"y must have {len(model.rfs)} entries, got {len(y)}")
    # running mean and variance of the raw inputs
    k = model.n_seen
    model.mean_x = (model.mean_x * k + x) / (k + 1)
    model.var_x = (model.var_x * k + (x - model.mean_x) ** 2) / (k + 1)
    model.n_seen += 1
    x = x / model.norm_in
    y = y / model.norm_out
    out = np.zeros(len(y))
    for o, rfs in enumerate(model.rfs):
        if not rfs:
            rfs.append(new_rf(model, x, y[o]))
            continue
        w_all = np.zeros(len(rfs))
        sw = swy = 0.0
        for i, rf in enumerate(rfs):
            dx = x - rf.c
            Mdx = rf.M @ dx
            w, dwdq, ddwdqdq = activation(np.sum(Mdx * Mdx), model.kernel)
            w_all[i] = w
            if w > W_UPDATE:
                yp, _ = update_rf(model, rf, x, y[o], w, dwdq, ddwdqdq, dx, Mdx)
                sw += w * rf.trust
                swy += w * rf.trust * yp
        out[o] = (swy / sw if sw > 0.0 else 0.0) * model.norm_out[o]
        # create or prune, decided on the activations before the update
        i_max = int(np.argmax(w_all))
        if w_all[i_max] <= model.w_gen:
            close = w_all[i_max] > 0.1 * model.w_gen and rfs[i_max].trust
            rfs.append(new_rf(model, x, y[o], rfs[i_max] if close else None))
        elif len(rfs) >= 2 and model.w_prune < 1.0:
            others = w_all.copy()
            others[i_max] = -np.inf
            i_sec = int(np.argmax(others))
            if w_all[i_sec] > model.w_prune:  # prune the wider one (smaller trace of D)
                i = i_max if np.trace(rfs[i_max].D) < np.trace(rfs[i_sec].D) else i_sec
                rfs[i] = rfs[-1]
                rfs.pop()
                model.n_pruned[o] += 1
    return out


def predict(model, X, return_std=False):
    """Predictions (n, n_out) at the rows of X (raw units), and with ``return_std`` the
    confidence bound (n, n_out) (inf where no trustworthy RF is active above ``cutoff``)."""
    X = np.atleast_2d(check_array(X, "X"))
    if X.ndim != 2 or X.shape[1] != len(model.norm_in):
        raise ValueError(f"X must have shape (n, {len(model.norm_in)}), got {np.shape(X)}")
    X = X / model.norm_in
    n = X.shape[1]
    Y = np.zeros((len(X), len(model.rfs)))
    S = np.full_like(Y, np.inf)
    for o, rfs in enumerate(model.rfs):
        for q, x in enumerate(X):
            sw = swy = sws = swyy = 0.0
            for rf in rfs:
                Mdx = rf.M @ (x - rf.c)
                w = activation(np.sum(Mdx * Mdx), model.kernel)[0]
                if not (w > model.cutoff and rf.trust):
                    continue
                n_eff = rf.nreg - (1 if rf.n_data[rf.nreg - 1] <= 2.0 * n else 0)
                yp, ss2, xc = rf.beta0, 0.0, x - rf.mean_x
                for j in range(n_eff):
                    sj = np.sum(rf.U[j] * xc)
                    yp += sj * rf.beta[j]
                    ss2 += sj * sj * (1.0 / rf.SSs2[j])
                    xc = xc - rf.P[j] * sj
                i = max(n_eff - 1, 0)
                gamma = rf.sum_ecv2[i] / (rf.sum_w[i] - rf.SSp)
                sw, swy = sw + w, swy + w * yp
                sws, swyy = sws + w * (gamma * (1.0 + w * ss2)), swyy + w * yp * yp
            if sw > 0.0:
                Y[q, o] = swy / sw
                S[q, o] = np.sqrt(abs(sws + swyy - swy * Y[q, o])) / sw
        Y[:, o] *= model.norm_out[o]
        S[:, o] *= model.norm_out[o]
    return (Y, S) if return_std else Y
