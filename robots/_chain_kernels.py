"""Compiled (numba) kernels of :mod:`robots.chain`, :mod:`robots.ik` and :mod:`robots.sim`.

(Longer than ~500 lines: the kinematics, the damped step and the IK iteration share their
scalar helpers, and a kernel calls only kernels of its own module.)

The numpy references they are tested against: :meth:`robots.chain.KinematicChain.evaluate` /
:meth:`~robots.chain.KinematicChain.jacobian` (forward kinematics and the geometric Jacobian),
:func:`robots.ik.damped_pinv_solve_svd` (the damped step) and :func:`robots.ik_reference.solve_reference`
(the IK iteration). Read those first; these kernels compute the same with loops over scalars.

A chain is passed as four arrays (see :meth:`robots.chain.KinematicChain.arrays`):
``pre`` (4, 4), the constant transform before the first joint; ``axes`` (k, 3) the joints' unit
axes in their frames; ``qidx`` (k,) their configuration indices; ``post`` (k, 4, 4) the constant
transform after each joint's rotation (up to the next joint or the chain's end).

The damped step: A = J Jᵀ (r × r, r = 6 or 3 rows). When A − ε² I has a Cholesky factor every
σ² > ε² and λ = 0; otherwise Newton's method on det(A − μI) gives σ_min² and the damping
λ² = scale (1 − σ_min²/ε²) λ_max², and Δq = Jᵀ (A + λ² I)⁻¹ e — the SVD formula
Σ σ_i/(σ_i² + λ²) v_i u_iᵀ e written with A. The null-space projection of a vector n is (eigenvectors by cyclic Jacobi where A is rank-deficient)
n − Σ_{σ_i² > 1e-18} Jᵀ u_i u_iᵀ J n / σ_i² (= n − Jᵀ A⁻¹ J n for a full-rank A).
IK targets of a batch are independent: :func:`ik_batch` runs them in parallel threads (numba
``prange``), each target's iteration the same as alone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_OPTS = dict(cache=True, nogil=True, fastmath=False)


@njit(**_OPTS)
def _chain_pass(pre, axes, qidx, post, q, R, p, ax_w, org_w, want):
    """Pose (R (3, 3), p (3,)) of the chain's end for configuration q, filled in place; with
    ``want`` the world axis and origin of each joint (ax_w, org_w (k, 3)). The running rotation
    and position are kept in scalars (registers)."""
    r00, r01, r02, p0 = pre[0, 0], pre[0, 1], pre[0, 2], pre[0, 3]
    r10, r11, r12, p1 = pre[1, 0], pre[1, 1], pre[1, 2], pre[1, 3]
    r20, r21, r22, p2 = pre[2, 0], pre[2, 1], pre[2, 2], pre[2, 3]
    k = axes.shape[0]
    for jt in range(k):
        ax, ay, az = axes[jt, 0], axes[jt, 1], axes[jt, 2]
        if want:
            ax_w[jt, 0] = r00 * ax + r01 * ay + r02 * az
            ax_w[jt, 1] = r10 * ax + r11 * ay + r12 * az
            ax_w[jt, 2] = r20 * ax + r21 * ay + r22 * az
            org_w[jt, 0], org_w[jt, 1], org_w[jt, 2] = p0, p1, p2
        th = q[qidx[jt]]
        c, s = math.cos(th), math.sin(th)
        if ax == 0.0 and ay == 0.0:  # about ±z: columns 0 and 1 rotate
            sz = s * az
            r00, r01 = c * r00 + sz * r01, -sz * r00 + c * r01
            r10, r11 = c * r10 + sz * r11, -sz * r10 + c * r11
            r20, r21 = c * r20 + sz * r21, -sz * r20 + c * r21
        else:
            C = 1.0 - c
            m00, m01, m02 = c + ax * ax * C, ax * ay * C - az * s, ax * az * C + ay * s
            m10, m11, m12 = ay * ax * C + az * s, c + ay * ay * C, ay * az * C - ax * s
            m20, m21, m22 = az * ax * C - ay * s, az * ay * C + ax * s, c + az * az * C
            r00, r01, r02 = (r00 * m00 + r01 * m10 + r02 * m20, r00 * m01 + r01 * m11 + r02 * m21,
                             r00 * m02 + r01 * m12 + r02 * m22)
            r10, r11, r12 = (r10 * m00 + r11 * m10 + r12 * m20, r10 * m01 + r11 * m11 + r12 * m21,
                             r10 * m02 + r11 * m12 + r12 * m22)
            r20, r21, r22 = (r20 * m00 + r21 * m10 + r22 * m20, r20 * m01 + r21 * m11 + r22 * m21,
                             r20 * m02 + r21 * m12 + r22 * m22)
        P00, P01, P02, P03 = post[jt, 0, 0], post[jt, 0, 1], post[jt, 0, 2], post[jt, 0, 3]
        P10, P11, P12, P13 = post[jt, 1, 0], post[jt, 1, 1], post[jt, 1, 2], post[jt, 1, 3]
        P20, P21, P22, P23 = post[jt, 2, 0], post[jt, 2, 1], post[jt, 2, 2], post[jt, 2, 3]
        p0 = r00 * P03 + r01 * P13 + r02 * P23 + p0
        p1 = r10 * P03 + r11 * P13 + r12 * P23 + p1
        p2 = r20 * P03 + r21 * P13 + r22 * P23 + p2
        r00, r01, r02 = (r00 * P00 + r01 * P10 + r02 * P20, r00 * P01 + r01 * P11 + r02 * P21,
                         r00 * P02 + r01 * P12 + r02 * P22)
        r10, r11, r12 = (r10 * P00 + r11 * P10 + r12 * P20, r10 * P01 + r11 * P11 + r12 * P21,
                         r10 * P02 + r11 * P12 + r12 * P22)
        r20, r21, r22 = (r20 * P00 + r21 * P10 + r22 * P20, r20 * P01 + r21 * P11 + r22 * P21,
                         r20 * P02 + r21 * P12 + r22 * P22)
    R[0, 0], R[0, 1], R[0, 2], p[0] = r00, r01, r02, p0
    R[1, 0], R[1, 1], R[1, 2], p[1] = r10, r11, r12, p1
    R[2, 0], R[2, 1], R[2, 2], p[2] = r20, r21, r22, p2


@njit(**_OPTS)
def _fill_jacobian(qidx, p, ax_w, org_w, J):
    """J (6, n) (zeroed by the caller) from the joints' world axes and origins: [a; a × (p − o)]."""
    for jt in range(qidx.shape[0]):
        c = qidx[jt]
        a0, a1, a2 = ax_w[jt, 0], ax_w[jt, 1], ax_w[jt, 2]
        d0, d1, d2 = p[0] - org_w[jt, 0], p[1] - org_w[jt, 1], p[2] - org_w[jt, 2]
        J[0, c] += a0
        J[1, c] += a1
        J[2, c] += a2
        J[3, c] += a1 * d2 - a2 * d1
        J[4, c] += a2 * d0 - a0 * d2
        J[5, c] += a0 * d1 - a1 * d0


@njit(**_OPTS)
def _set_jacobian(qidx, p, ax_w, org_w, J):
    """The columns of the chain's joints of J (6, n): [a; a × (p − o)] (each joint once on a chain)."""
    for jt in range(qidx.shape[0]):
        c = qidx[jt]
        a0, a1, a2 = ax_w[jt, 0], ax_w[jt, 1], ax_w[jt, 2]
        d0, d1, d2 = p[0] - org_w[jt, 0], p[1] - org_w[jt, 1], p[2] - org_w[jt, 2]
        J[0, c] = a0
        J[1, c] = a1
        J[2, c] = a2
        J[3, c] = a1 * d2 - a2 * d1
        J[4, c] = a2 * d0 - a0 * d2
        J[5, c] = a0 * d1 - a1 * d0


@njit(**_OPTS)
def fk_batch(pre, axes, qidx, post, Q, T):
    """Poses T (m, 4, 4) of the chain's end for configurations Q (m, n)."""
    k = axes.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    dummy = np.empty((k, 3))
    for m in range(Q.shape[0]):
        _chain_pass(pre, axes, qidx, post, Q[m], R, p, dummy, dummy, False)
        for i in range(3):
            for j in range(3):
                T[m, i, j] = R[i, j]
            T[m, i, 3] = p[i]
            T[m, 3, i] = 0.0
        T[m, 3, 3] = 1.0


@njit(**_OPTS)
def fk_jacobian_batch(pre, axes, qidx, post, Q, T, J):
    """Poses T (m, 4, 4) and Jacobians J (m, 6, n) (rows [ω; v]) for configurations Q (m, n)."""
    k = axes.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    ax_w = np.empty((k, 3))
    org_w = np.empty((k, 3))
    n = Q.shape[1]
    on_chain = np.zeros(n, np.bool_)
    for jt in range(k):
        on_chain[qidx[jt]] = True
    for m in range(Q.shape[0]):
        _chain_pass(pre, axes, qidx, post, Q[m], R, p, ax_w, org_w, True)
        for i in range(3):
            for j in range(3):
                T[m, i, j] = R[i, j]
            T[m, i, 3] = p[i]
            T[m, 3, i] = 0.0
        T[m, 3, 3] = 1.0
        Jm = J[m]
        for c in range(n):
            if not on_chain[c]:
                for r in range(6):
                    Jm[r, c] = 0.0
        _set_jacobian(qidx, p, ax_w, org_w, Jm)


# ---------------------------------------------------------------------------------- damped step
@njit(**_OPTS)
def _cholesky(A, shift, L):
    """Cholesky factor L of A + shift I (lower, in place); False when not positive definite."""
    r = A.shape[0]
    for i in range(r):
        for j in range(i + 1):
            s = A[i, j] + (shift if i == j else 0.0)
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    return True


@njit(**_OPTS)
def _cholesky_solve(L, b, y):
    """y = (L Lᵀ)⁻¹ b."""
    r = L.shape[0]
    for i in range(r):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(r - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, r):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]


@njit(**_OPTS)
def _jacobi_eigh(A, w, V, B, want_vectors):
    """Eigenvalues w (r,) and, with ``want_vectors``, eigenvectors V (r, r) (columns) of the
    symmetric A by cyclic Jacobi rotations (B (r, r) is work space)."""
    r = A.shape[0]
    diag = 0.0
    for i in range(r):
        for j in range(r):
            B[i, j] = A[i, j]
            if want_vectors:
                V[i, j] = 1.0 if i == j else 0.0
        diag += A[i, i] * A[i, i]
    for _sweep in range(30):
        off = 0.0
        for i in range(r):
            for j in range(i + 1, r):
                off += B[i, j] * B[i, j]
        if off <= 1e-34 * diag or off < 1e-300:  # off-diagonal at rounding level
            break
        for pp in range(r):
            for qq in range(pp + 1, r):
                apq = B[pp, qq]
                if apq == 0.0:
                    continue
                theta = (B[qq, qq] - B[pp, pp]) / (2.0 * apq)
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                # B <- Gᵀ B G on the symmetric matrix: rows/columns pp and qq
                bpp, bqq = B[pp, pp], B[qq, qq]
                for k in range(r):
                    if k != pp and k != qq:
                        bkp, bkq = B[k, pp], B[k, qq]
                        nkp, nkq = c * bkp - s * bkq, s * bkp + c * bkq
                        B[k, pp] = nkp
                        B[pp, k] = nkp
                        B[k, qq] = nkq
                        B[qq, k] = nkq
                B[pp, pp] = bpp - t * apq
                B[qq, qq] = bqq + t * apq
                B[pp, qq] = 0.0
                B[qq, pp] = 0.0
                if want_vectors:
                    for k in range(r):
                        vkp, vkq = V[k, pp], V[k, qq]
                        V[k, pp] = c * vkp - s * vkq
                        V[k, qq] = s * vkp + c * vkq
    for i in range(r):
        w[i] = B[i, i]


@njit(**_OPTS)
def _smallest_eigenvalue(A, L, x):
    """Smallest eigenvalue of the symmetric positive semi-definite A by Newton's method on
    det(A − μ I) from μ = 0: μ ← μ + 1 / tr((A − μ I)⁻¹) (each step at most the distance to the
    smallest eigenvalue, so μ rises to it from below; tr from the Cholesky factor, ‖L⁻¹‖_F²; x (r,) work space).
    0 when A has no Cholesky factor (singular to rounding)."""
    r = A.shape[0]
    mu = 0.0
    for _it in range(100):
        if not _cholesky(A, -mu, L):
            break  # μ reached the eigenvalue to rounding
        tr = 0.0
        for j in range(r):  # column j of L⁻¹
            x[j] = 1.0 / L[j, j]
            tr += x[j] * x[j]
            for i in range(j + 1, r):
                s = 0.0
                for k in range(j, i):
                    s += L[i, k] * x[k]
                x[i] = -s / L[i, i]
                tr += x[i] * x[i]
        step = 1.0 / tr
        mu += step
        if step <= 1e-15 * mu:
            break
    return mu


@njit(**_OPTS)
def _pinv_accumulate(J, V, w, b, sign, dq, t_r):
    """dq += sign Σ_{w_k > 1e-18} Jᵀ v_k (v_kᵀ b) / w_k (the pseudo-inverse over the kept eigenpairs)."""
    r, n = J.shape
    for k in range(r):
        if w[k] > 1e-18:
            s = 0.0
            for i in range(r):
                s += V[i, k] * b[i]
            s *= sign / w[k]
            for c in range(n):
                t = 0.0
                for i in range(r):
                    t += J[i, c] * V[i, k]
                dq[c] += t * s


@njit(**_OPTS)
def damped_step(J, e, lambda_max, epsilon, nv, use_nv, scale, dq, work):
    """dq (n,) = the damped least-squares step for J (r, n) dq ≈ e (r,), plus the null-space
    projection of nv (n,) when ``use_nv`` (the module docstring's formulas); work (5, r, r)."""
    r, n = J.shape
    A, L, V, B = work[0], work[1], work[2], work[3]
    y, w, Jn = work[4, 0], work[4, 1], work[4, 2]
    for i in range(r):
        for j in range(i + 1):
            s = 0.0
            for c in range(n):
                s += J[i, c] * J[j, c]
            A[i, j] = s
            A[j, i] = s
    eps2 = epsilon * epsilon
    have_eig = False
    have_vec = False
    if _cholesky(A, -eps2, L):  # every σ² > ε²: no damping
        lam2 = 0.0
        emin = eps2
    else:
        emin = _smallest_eigenvalue(A, L, w)
        have_eig = True
        lam2 = scale * (1.0 - emin / eps2) * lambda_max * lambda_max
    for c in range(n):
        dq[c] = 0.0
    factored = False  # L holds the factor of A + lam2 I
    if lam2 > 0.0 or not have_eig:
        factored = _cholesky(A, lam2, L)
    if factored:
        _cholesky_solve(L, e, y)
        for c in range(n):
            s = 0.0
            for i in range(r):
                s += J[i, c] * y[i]
            dq[c] = s
    else:  # λ² = 0 with a singular A: the pseudo-inverse over σ² > 1e-18
        _jacobi_eigh(A, w, V, B, True)
        have_vec = True
        _pinv_accumulate(J, V, w, e, 1.0, dq, y)
    if use_nv:
        for i in range(r):
            s = 0.0
            for c in range(n):
                s += J[i, c] * nv[c]
            Jn[i] = s
        for c in range(n):
            dq[c] += nv[c]
        full = emin > 1e-18
        if full and lam2 != 0.0:
            full = _cholesky(A, 0.0, L)
        elif full and not factored:
            full = False
        if full:
            _cholesky_solve(L, Jn, y)
            for c in range(n):
                s = 0.0
                for i in range(r):
                    s += J[i, c] * y[i]
                dq[c] -= s
        else:
            if not have_vec:
                _jacobi_eigh(A, w, V, B, True)
            _pinv_accumulate(J, V, w, Jn, -1.0, dq, y)


@njit(**_OPTS)
def rotation_error(Rt, R, out):
    """out (3,) = rotation vector of Rt Rᵀ (as :func:`robots.ik.rotation_error`)."""
    # E = Rt Rᵀ in scalars (no allocation on the iteration's path)
    e00 = Rt[0, 0] * R[0, 0] + Rt[0, 1] * R[0, 1] + Rt[0, 2] * R[0, 2]
    e11 = Rt[1, 0] * R[1, 0] + Rt[1, 1] * R[1, 1] + Rt[1, 2] * R[1, 2]
    e22 = Rt[2, 0] * R[2, 0] + Rt[2, 1] * R[2, 1] + Rt[2, 2] * R[2, 2]
    e01 = Rt[0, 0] * R[1, 0] + Rt[0, 1] * R[1, 1] + Rt[0, 2] * R[1, 2]
    e10 = Rt[1, 0] * R[0, 0] + Rt[1, 1] * R[0, 1] + Rt[1, 2] * R[0, 2]
    e02 = Rt[0, 0] * R[2, 0] + Rt[0, 1] * R[2, 1] + Rt[0, 2] * R[2, 2]
    e20 = Rt[2, 0] * R[0, 0] + Rt[2, 1] * R[0, 1] + Rt[2, 2] * R[0, 2]
    e12 = Rt[1, 0] * R[2, 0] + Rt[1, 1] * R[2, 1] + Rt[1, 2] * R[2, 2]
    e21 = Rt[2, 0] * R[1, 0] + Rt[2, 1] * R[1, 1] + Rt[2, 2] * R[1, 2]
    cos = (e00 + e11 + e22 - 1.0) * 0.5
    cos = min(1.0, max(-1.0, cos))
    w0, w1, w2 = e21 - e12, e02 - e20, e10 - e01
    s = 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    angle = math.atan2(s, cos)
    if s < 1e-9:
        if cos > 0:
            out[0], out[1], out[2] = 0.5 * w0, 0.5 * w1, 0.5 * w2
            return
        E = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                E[i, j] = Rt[i, 0] * R[j, 0] + Rt[i, 1] * R[j, 1] + Rt[i, 2] * R[j, 2]
        k = 0
        best = -1e300
        for i in range(3):
            mii = (E[i, i] + 1.0) * 0.5
            if mii > best:
                best, k = mii, i
        d = math.sqrt(max(best, 1e-300))
        for i in range(3):
            out[i] = (E[i, k] + (1.0 if i == k else 0.0)) * 0.5 / d * angle
        return
    f = angle / (2.0 * s)
    out[0], out[1], out[2] = w0 * f, w1 * f, w2 * f


# ---------------------------------------------------------------------------------- IK
@njit(**_OPTS)
def ik_attempt(pre, axes, qidx, post, p_t, R_t, use_rot, q_start, lo, hi, posture, null_gain, tol_pos,
               tol_rot, max_iter, lambda_max, epsilon, max_step, stall_iter, best_q, best_v):
    """One attempt of the DLS IK of :func:`robots.ik_reference.solve_reference` from ``q_start``.

    ``best_q`` (n,) and ``best_v`` = [score, pos error, rot error, total iterations] (4,) carry the
    best iterate over the attempts (updated in place). Returns True when the tolerance was met.
    """
    n = q_start.shape[0]
    k = axes.shape[0]
    q = q_start.copy()
    R = np.empty((3, 3))
    p = np.empty(3)
    ax_w = np.empty((k, 3))
    org_w = np.empty((k, 3))
    J6 = np.zeros((6, n))
    r = 6 if use_rot else 3
    Jt = np.empty((r, n))
    e = np.empty(r)
    er_v = np.empty(3)
    nv = np.empty(n)
    nvf = np.empty(n)
    dq = np.empty(n)
    q_new = np.empty(n)
    free = np.empty(n, np.bool_)
    work = np.empty((5, r, r))
    use_nv = null_gain > 0
    attempt_best = np.inf
    since = 0
    for _it in range(max_iter):
        best_v[3] += 1.0
        _chain_pass(pre, axes, qidx, post, q, R, p, ax_w, org_w, True)
        J6[:, :] = 0.0
        _fill_jacobian(qidx, p, ax_w, org_w, J6)
        e0, e1, e2 = p_t[0] - p[0], p_t[1] - p[1], p_t[2] - p[2]
        ep = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if use_rot:
            rotation_error(R_t, R, er_v)
            er = math.sqrt(er_v[0] * er_v[0] + er_v[1] * er_v[1] + er_v[2] * er_v[2])
        else:
            er = 0.0
        score = ep + 0.1 * er
        if score < best_v[0]:
            best_v[0], best_v[1], best_v[2] = score, ep, er
            best_q[:] = q
        if ep < tol_pos and er < tol_rot:
            return True
        if score < 0.99 * attempt_best:
            attempt_best, since = score, 0
        else:
            since += 1
            if since >= stall_iter:
                return False
        if ep > 0.2:
            f = 0.2 / ep
            e0, e1, e2 = e0 * f, e1 * f, e2 * f
        off = 0
        if use_rot:
            f = 0.5 / er if er > 0.5 else 1.0
            e[0], e[1], e[2] = er_v[0] * f, er_v[1] * f, er_v[2] * f
            off = 3
        e[off], e[off + 1], e[off + 2] = e0, e1, e2
        if use_nv:
            for c in range(n):
                nv[c] = null_gain * (posture[c] - q[c])
        for c in range(n):
            free[c] = True
        scale = min(1.0, score / 0.02)
        for _clamp in range(3):
            for c in range(n):
                fc = 1.0 if free[c] else 0.0
                for i in range(r):
                    Jt[i, c] = J6[6 - r + i, c] * fc
                nvf[c] = nv[c] * fc if use_nv else 0.0
            damped_step(Jt, e, lambda_max, epsilon, nvf, use_nv, scale, dq, work)
            big = 0.0
            for c in range(n):
                if not free[c]:
                    dq[c] = 0.0
                a = abs(dq[c])
                if a > big:
                    big = a
            if big > max_step:
                f = max_step / big
                for c in range(n):
                    dq[c] *= f
            any_out = False
            for c in range(n):
                q_new[c] = q[c] + dq[c]
                out = (q_new[c] < lo[c] and dq[c] < 0) or (q_new[c] > hi[c] and dq[c] > 0)
                if out and free[c]:
                    any_out = True
                    free[c] = False
            if not any_out:
                break
        for c in range(n):
            v = q_new[c]
            q[c] = lo[c] if v < lo[c] else (hi[c] if v > hi[c] else v)
    return False


@njit(cache=True, nogil=True, parallel=True)
def ik_batch(pre, axes, qidx, post, P_t, R_t, use_rot, starts, lo, hi, posture, null_gain, tol_pos, tol_rot,
             max_iter, lambda_max, epsilon, max_step, stall_iter, best_q, best_v, success):
    """One attempt for each of m targets (P_t (m, 3), R_t (m, 3, 3)) from starts (m, n), postures (m, n);
    best_q (m, n), best_v (m, 4) and success (m,) as :func:`ik_attempt`'s, updated in place."""
    for m in prange(P_t.shape[0]):
        success[m] = ik_attempt(pre, axes, qidx, post, P_t[m], R_t[m], use_rot, starts[m], lo, hi, posture[m],
                                null_gain, tol_pos, tol_rot, max_iter, lambda_max, epsilon, max_step, stall_iter,
                                best_q[m], best_v[m])


@njit(**_OPTS)
def ik_batch_serial(pre, axes, qidx, post, P_t, R_t, use_rot, starts, lo, hi, posture, null_gain, tol_pos, tol_rot,
             max_iter, lambda_max, epsilon, max_step, stall_iter, best_q, best_v, success):
    """One attempt for each of m targets (P_t (m, 3), R_t (m, 3, 3)) from starts (m, n), postures (m, n);
    best_q (m, n), best_v (m, 4) and success (m,) as :func:`ik_attempt`'s, updated in place."""
    for m in range(P_t.shape[0]):
        success[m] = ik_attempt(pre, axes, qidx, post, P_t[m], R_t[m], use_rot, starts[m], lo, hi, posture[m],
                                null_gain, tol_pos, tol_rot, max_iter, lambda_max, epsilon, max_step, stall_iter,
                                best_q[m], best_v[m])


@njit(**_OPTS)
def dls_velocity_step(pre, axes, qidx, post, q, xdot, orientation, lambda_max, epsilon, nv, use_nv, inv_vlim,
                      limit_velocity):
    """Joint velocities (n,) of :func:`robots.ik.dls_velocity` at q (n,) for the task velocity xdot
    ((3,) or the twist (6,) with ``orientation``), velocity limits by uniform scaling."""
    n = q.shape[0]
    k = axes.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    ax_w = np.empty((k, 3))
    org_w = np.empty((k, 3))
    J6 = np.zeros((6, n))
    _chain_pass(pre, axes, qidx, post, q, R, p, ax_w, org_w, True)
    _fill_jacobian(qidx, p, ax_w, org_w, J6)
    r = 6 if orientation else 3
    Jt = J6[6 - r:].copy()
    dq = np.empty(n)
    damped_step(Jt, xdot, lambda_max, epsilon, nv, use_nv, 1.0, dq, np.empty((5, r, r)))
    if limit_velocity:
        ratio = 0.0
        for c in range(n):
            a = abs(dq[c]) * inv_vlim[c]
            if a > ratio:
                ratio = a
        if ratio > 1.0:
            for c in range(n):
                dq[c] /= ratio
    return dq


@njit(**_OPTS)
def pose_status(T):
    """0 for a finite pose T (4, 4) with a rotation block (orthonormal to 1e-6, det > 0) and last
    row [0, 0, 0, 1] (to 1e-12); 1 non-finite, 2 not a rotation, 3 a bad last row."""
    for i in range(4):
        for j in range(4):
            if not math.isfinite(T[i, j]):
                return 1
    for i in range(3):
        for j in range(3):
            s = T[0, i] * T[0, j] + T[1, i] * T[1, j] + T[2, i] * T[2, j]
            if abs(s - (1.0 if i == j else 0.0)) > 1e-6:
                return 2
    det = (T[0, 0] * (T[1, 1] * T[2, 2] - T[1, 2] * T[2, 1]) - T[0, 1] * (T[1, 0] * T[2, 2] - T[1, 2] * T[2, 0])
           + T[0, 2] * (T[1, 0] * T[2, 1] - T[1, 1] * T[2, 0]))
    if det < 0:
        return 2
    if abs(T[3, 0]) > 1e-12 or abs(T[3, 1]) > 1e-12 or abs(T[3, 2]) > 1e-12 or abs(T[3, 3] - 1.0) > 1e-12:
        return 3
    return 0


@njit(**_OPTS)
def fk_jacobian_one(pre, axes, qidx, post, q, J, T):
    """Jacobian J (6, n) (rows [ω; v]) and pose T (4, 4) of the chain's end at one configuration q (n,),
    into the given arrays (the 1 kHz loop of :mod:`robots.sim`)."""
    k = axes.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    ax_w = np.empty((k, 3))
    org_w = np.empty((k, 3))
    _chain_pass(pre, axes, qidx, post, q, R, p, ax_w, org_w, True)
    for i in range(3):
        for j in range(3):
            T[i, j] = R[i, j]
        T[i, 3] = p[i]
        T[3, i] = 0.0
    T[3, 3] = 1.0
    J[:, :] = 0.0
    _fill_jacobian(qidx, p, ax_w, org_w, J)


@njit(**_OPTS)
def damped_velocity(J6, e, orientation, lambda_max, epsilon, nv, use_nv):
    """The damped step dq (n,) for the translational rows of J6 (6, n) (or all six with
    ``orientation``) and the task vector e ((3,) or (6,)), null-space vector nv when ``use_nv``."""
    n = J6.shape[1]
    r = 6 if orientation else 3
    Jt = J6[6 - r:].copy()
    dq = np.empty(n)
    damped_step(Jt, e, lambda_max, epsilon, nv, use_nv, 1.0, dq, np.empty((5, r, r)))
    return dq


@njit(**_OPTS)
def dls_velocity_checked(pre, axes, qidx, post, q, xdot, orientation, lambda_max, epsilon, posture, null_gain,
                         use_nv, vlim, limit_velocity):
    """:func:`dls_velocity_step` for the public :func:`robots.ik.dls_velocity`, with its argument checks
    that cost a Python caller most: q (n,), xdot and (with ``use_nv``) posture finite, the null-space
    vector null_gain (posture − q) formed here and the velocity limits vlim (n,) divided here
    (as the numpy path, |q̇_i| / vlim_i). Returns an empty array when q, xdot or posture is not
    finite (the caller then runs its full checks, which name the argument)."""
    n = q.shape[0]
    for c in range(n):
        if not math.isfinite(q[c]):
            return np.empty(0)
    for i in range(xdot.shape[0]):
        if not math.isfinite(xdot[i]):
            return np.empty(0)
    nv = np.empty(n)
    if use_nv:
        for c in range(n):
            if not math.isfinite(posture[c]):
                return np.empty(0)
            nv[c] = null_gain * (posture[c] - q[c])
    k = axes.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    ax_w = np.empty((k, 3))
    org_w = np.empty((k, 3))
    r = 6 if orientation else 3
    J6 = np.zeros((6, n))
    _chain_pass(pre, axes, qidx, post, q, R, p, ax_w, org_w, True)
    _fill_jacobian(qidx, p, ax_w, org_w, J6)
    Jt = J6[6 - r:].copy()
    dq = np.empty(n)
    damped_step(Jt, xdot, lambda_max, epsilon, nv, use_nv, 1.0, dq, np.empty((5, r, r)))
    if limit_velocity:
        ratio = 0.0
        for c in range(n):
            a = abs(dq[c]) / vlim[c]
            if a > ratio:
                ratio = a
        if ratio > 1.0:
            for c in range(n):
                dq[c] /= ratio
    return dq


@njit(**_OPTS)
def pose_status_batch(T):
    """:func:`pose_status` of each pose T (m, 4, 4): the index of the first bad pose, or −1."""
    for m in range(T.shape[0]):
        if pose_status(T[m]) != 0:
            return m
    return -1


@njit(cache=True, nogil=True, parallel=True)
def fk_jacobian_batch_parallel(pre, axes, qidx, post, Q, T, J):
    """:func:`fk_jacobian_batch` with the configurations spread over numba's threads (blocks of
    256 configurations, each with its own work arrays; the same numbers)."""
    m_all = Q.shape[0]
    nblk = (m_all + 255) // 256
    for b in prange(nblk):
        lo = b * 256
        hi = min(m_all, lo + 256)
        fk_jacobian_batch(pre, axes, qidx, post, Q[lo:hi], T[lo:hi], J[lo:hi])
