"""SEDS's convex step: the linear systems A_k by least squares under Lyapunov inequalities.

Given the gating h_k of the mixture (:mod:`ds.seds_mixture`) and a Lyapunov matrix P,
the A_k of ξ̇ = Σ_k h_k(ξ) A_k (ξ − ξ*) minimise

    Σ_i ‖Σ_k h_ik A_k x_i − v_i‖²   subject to   A_kᵀ P + P A_k ⪯ −margin·I  (every k),

a semidefinite program, linear in the stacked A_k. The regressor matrix is compressed
once by a QR factorisation, so the program's size does not depend on the number of
samples; the cvxpy problem is built once per (K, d) and re-solved with new parameters,
without warm start (:func:`ds.lyapunov.solve_cvxpy`), so that the result does not depend
on what was solved before.
Clarabel solves it, SCS is the fallback (:func:`ds.lyapunov.solve_cvxpy`), and a
failure of both raises. The returned A_k are verified against the margin.
"""

from __future__ import annotations

import logging

import numpy as np

from ds.lyapunov import lyapunov_margins, shift_to_margin, solve_cvxpy
from ds.seds_mixture import MARGIN_SAFETY
from probmp.validation import check_array, check_positive

__all__ = ["solve_stable_systems"]

logger = logging.getLogger(__name__)

# cvxpy problems for the A_k, built once per (K, d) and re-solved with new parameters
_SDP_CACHE: dict = {}


def solve_stable_systems(x, v, h, P, margin, solver, ridge=1e-6):
    """The A_k minimising Σ_i ‖Σ_k h_ik A_k x_i − v_i‖² s.t. A_kᵀP + PA_k ⪯ −margin I.

    Parameters
    ----------
    x : ndarray (n, d)
        Positions relative to the target (scaled units).
    v : ndarray (n, d)
        Velocities (scaled units).
    h : ndarray (n, K)
        Responsibilities.
    P : ndarray (d, d)
        Lyapunov matrix.
    margin : float
        Required margin; the program enforces ``margin · MARGIN_SAFETY``.
    solver : str
        First cvxpy solver; SCS is tried if it fails.
    ridge : float
        Ridge weight per sample on the entries of the A_k.

    Returns
    -------
    A : ndarray (K, d, d)
        Verified: max_k λ_max(A_kᵀP + PA_k) ≤ −margin (repaired by
        :func:`ds.lyapunov.shift_to_margin` if the solver's tolerance left a tiny violation).

    Raises
    ------
    RuntimeError
        If every solver fails or returns A_k that miss the margin by more than 10%.
    """
    import cvxpy as cp

    x = check_array(x, "x", ndim=2)
    v = check_array(v, "v", shape=x.shape)
    h = check_array(h, "h", shape=(x.shape[0], None))
    P = check_array(P, "P", shape=(x.shape[1], x.shape[1]))
    margin = check_positive(margin, "margin", strict=False)
    ridge = check_positive(ridge, "ridge", strict=False)
    if not isinstance(solver, str):
        raise TypeError(f"solver must be a solver name (str), got {type(solver).__name__}")
    n, d = x.shape
    K = h.shape[1]
    m = K * d * d
    # Φ[(i, a), (k, a, b)] = h_ik x_ib: (Σ_k h_ik A_k x_i)_a with A_k flattened row-major
    eye = np.eye(d)
    Phi = (h[:, None, :, None, None] * eye[None, :, None, :, None] * x[:, None, None, None, :]).reshape(n * d, m)
    lam = ridge * max(n, 1)
    Phi = np.vstack([Phi, np.sqrt(lam) * np.eye(m)])
    y = np.concatenate([v.reshape(-1), np.zeros(m)])
    Q, R = np.linalg.qr(Phi)
    c = Q.T @ y
    key = (K, d)
    if key not in _SDP_CACHE:
        a = cp.Variable(m)
        R_par = cp.Parameter((m, m))
        c_par = cp.Parameter(m)
        P_par = cp.Parameter((d, d), PSD=True)
        margin_par = cp.Parameter(nonneg=True)
        cons = []
        for k in range(K):
            Ak = cp.reshape(a[k * d * d:(k + 1) * d * d], (d, d), order="C")
            Mk = Ak.T @ P_par + P_par @ Ak
            cons.append(0.5 * (Mk + Mk.T) + margin_par * eye << 0)
        prob = cp.Problem(cp.Minimize(cp.sum_squares(R_par @ a - c_par)), cons)
        _SDP_CACHE[key] = (prob, a, R_par, c_par, P_par, margin_par)
    prob, a, R_par, c_par, P_par, margin_par = _SDP_CACHE[key]
    scale = max(float(np.abs(R).max()), 1e-300)
    R_par.value = R / scale
    c_par.value = c / scale
    P_par.value = P
    margin_par.value = margin * MARGIN_SAFETY
    what = f"SEDS A_k semidefinite program (K={K}, d={d})"
    errors = []
    for name in dict.fromkeys([solver.upper(), "SCS"]):
        try:
            used = solve_cvxpy(prob, name, what=what)
        except RuntimeError as exc:
            errors.append(str(exc))
            continue
        A = np.asarray(a.value, dtype=float).reshape(K, d, d)
        worst = float(np.max(lyapunov_margins(A, P)))
        if worst <= -margin:
            return A
        if worst <= -0.9 * margin:
            # a solver-tolerance effect: shift the violators by exactly their violation
            return shift_to_margin(A, P, margin * MARGIN_SAFETY)
        errors.append(f"{what}: solver {used} returned A_k with Lyapunov margin {worst:.3g}, "
                      f"required <= {-margin:.3g}")
        logger.warning(errors[-1])
    raise RuntimeError("; ".join(errors))
