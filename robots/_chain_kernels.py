"""Compiled (numba) kernels of :mod:`robots.chain`, :mod:`robots.ik` and :mod:`robots.sim`.

(Longer than ~500 lines: the kinematics, the damped step and the IK iteration share their
scalar helpers, and a kernel calls only kernels of its own module.)

The numpy references they are tested against: :meth:`robots.chain.KinematicChain.evaluate` /
:meth:`~robots.chain.KinematicChain.jacobian` (forward kinematics and the geometric Jacobian),
:func:`robots.ik.damped_pinv_solve_svd` (the damped step), :func:`robots.ik_reference.solve_reference`
(the IK iteration), :func:`robots.ik_reference.neighbour_starts_reference` (the restarts'
nearest solved targets) and :func:`robots.ik_reference.limit_aware_velocity_reference` (the
controller's joint-limit-aware step, :func:`limit_aware_velocity`: the IK's clamping loop,
:func:`_drop_outward`, on the controller's damped step). Read those first; these kernels compute
the same with loops over scalars.

A chain is passed as four arrays (see :meth:`robots.chain.KinematicChain.arrays`):
``pre`` (4, 4), the constant transform before the first joint; ``axes`` (k, 3) the joints' unit
axes in their frames; ``qidx`` (k,) their configuration indices; ``post`` (k, 4, 4) the constant
transform after each joint's rotation (up to the next joint or the chain's end).

The damped step: A = J Jᵀ (r × r, r = 6 or 3 rows). When A − ε² I has a Cholesky factor every
σ² > ε² and λ = 0; otherwise Newton's method on det(A − μI) gives σ_min² and the damping
λ² = scale (1 − σ_min²/ε²) λ_max², and Δq = Jᵀ (A + λ² I)⁻¹ e — the SVD formula
Σ σ_i/(σ_i² + λ²) v_i u_iᵀ e written with A. The null-space projection of a vector n is
n − Σ_{σ_i² > 1e-18} Jᵀ u_i u_iᵀ J n / σ_i² (= n − Jᵀ A⁻¹ J n for a full-rank A); where A is
rank-deficient, :func:`damped_step` takes A's eigenvectors (cyclic Jacobi) and the IK's step
(:func:`_ik_step_singular`) the same projection n − Jᵀ G J n with the generalised inverse G of a
pivoted Cholesky factorisation (:func:`_pivoted_cholesky`).
IK targets of a batch are independent: :func:`ik_batch` runs them in parallel threads (numba
``prange``), each target's iteration the same as alone.
"""

from __future__ import annotations

import math

import numpy as np
import numba
from numba import njit, prange

_OPTS = dict(cache=True, nogil=True, fastmath=False)
_INLINE = dict(_OPTS, inline="always")  # small helpers of the IK iteration: no call, no reference counts


@njit(**_INLINE)
def _post_multiply(post, jt, r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2):
    """The running pose (R, p) times joint ``jt``'s fixed transform after it, ``post[jt]`` (4, 4):
    (R P_R, R P_p + p), returned as 12 scalars (kept in registers by the two chain passes)."""
    P00, P01, P02, P03 = post[jt, 0, 0], post[jt, 0, 1], post[jt, 0, 2], post[jt, 0, 3]
    P10, P11, P12, P13 = post[jt, 1, 0], post[jt, 1, 1], post[jt, 1, 2], post[jt, 1, 3]
    P20, P21, P22, P23 = post[jt, 2, 0], post[jt, 2, 1], post[jt, 2, 2], post[jt, 2, 3]
    p0 = r00 * P03 + r01 * P13 + r02 * P23 + p0
    p1 = r10 * P03 + r11 * P13 + r12 * P23 + p1
    p2 = r20 * P03 + r21 * P13 + r22 * P23 + p2
    return (r00 * P00 + r01 * P10 + r02 * P20, r00 * P01 + r01 * P11 + r02 * P21, r00 * P02 + r01 * P12 + r02 * P22,
            r10 * P00 + r11 * P10 + r12 * P20, r10 * P01 + r11 * P11 + r12 * P21, r10 * P02 + r11 * P12 + r12 * P22,
            r20 * P00 + r21 * P10 + r22 * P20, r20 * P01 + r21 * P11 + r22 * P21, r20 * P02 + r21 * P12 + r22 * P22,
            p0, p1, p2)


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
        r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2 = _post_multiply(
            post, jt, r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2)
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


@njit(**_INLINE)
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
        _scale_to_limits(dq, inv_vlim)
    return dq


@njit(**_INLINE)
def _scale_to_limits(dq, inv_vlim):
    """dq (n,) /= max_i |dq_i| inv_vlim_i where that exceeds 1 (velocity limits by uniform scaling)."""
    ratio = 0.0
    for c in range(dq.shape[0]):
        a = abs(dq[c]) * inv_vlim[c]
        if a > ratio:
            ratio = a
    if ratio > 1.0:
        for c in range(dq.shape[0]):
            dq[c] /= ratio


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
def clip(q, lo, hi):
    """A new array min(max(q, lo), hi) (q, lo, hi (n,); np.clip's numbers)."""
    out = np.empty_like(q)
    for c in range(q.shape[0]):
        v = q[c]
        out[c] = lo[c] if v < lo[c] else (hi[c] if v > hi[c] else v)
    return out


@njit(**_OPTS)
def pose_status_batch(T):
    """:func:`pose_status` of each pose T (m, 4, 4): the index of the first bad pose, or −1."""
    for m in range(T.shape[0]):
        if pose_status(T[m]) != 0:
            return m
    return -1


# ---------------------------------------------------------------------------------- z-form chain
# The batched kinematics and the IK run on the chain of robots.chain.KinematicChain.z_arrays: every
# joint about its frame's +z, pre · Rz(q_0) · post_0 · Rz(q_1) · post_1 ⋯ (one rotation of two
# columns per joint; joint j's world axis is the third column of the running rotation).
_INV_PIO2 = 6.36619772367581382433e-01  # 2/π
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of π/2 (k · _PIO2_1 exact for |k| < 2^20)
_PIO2_1T = 6.07710050650619224932e-11  # π/2 − _PIO2_1
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
SINCOS_LIMIT = 1e5  # |θ| below which _sincos is within an ulp or two of libm (else libm is called)
_B = 64  # configurations per block of the batched kinematics


@njit(**_INLINE)
def _sincos(th):
    """(sin θ, cos θ) without a library call, so that a loop of them vectorises: θ = k π/2 + x with
    |x| <= π/4 (two-part Cody–Waite reduction, exact for |θ| < SINCOS_LIMIT), then fdlibm's kernel
    polynomials of sin and cos on x (< 1 ulp) and the quadrant k mod 4 — all in floating point (k
    and k mod 4 as doubles, the quadrant's swaps and signs as selects: AVX2 has no vector
    conversion between int64 and double, which kept the loop scalar)."""
    kf = np.floor(th * _INV_PIO2 + 0.5)
    x = (th - kf * _PIO2_1) - kf * _PIO2_1T
    z = x * x
    sn = x + z * x * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    qm = kf - 4.0 * np.floor(kf * 0.25)  # k mod 4 in {0, 1, 2, 3}, exact
    odd = (qm == 1.0) | (qm == 3.0)
    s_out = cs if odd else sn
    c_out = sn if odd else cs
    s_out = -s_out if qm >= 2.0 else s_out
    c_out = -c_out if ((qm == 1.0) | (qm == 2.0)) else c_out
    return s_out, c_out


@njit(**_INLINE)
def _chain_pass_z(pre, qidx, post, q, R, p, J6, want):
    """Pose (R (3, 3), p (3,)) of the z-form chain's end at q (n,); with ``want`` the chain's
    Jacobian J6 (6, k) (column j for joint j, rows [a; a × (p − o)])."""
    r00, r01, r02, p0 = pre[0, 0], pre[0, 1], pre[0, 2], pre[0, 3]
    r10, r11, r12, p1 = pre[1, 0], pre[1, 1], pre[1, 2], pre[1, 3]
    r20, r21, r22, p2 = pre[2, 0], pre[2, 1], pre[2, 2], pre[2, 3]
    k = qidx.shape[0]
    for jt in range(k):
        if want:
            J6[0, jt], J6[1, jt], J6[2, jt] = r02, r12, r22
            J6[3, jt], J6[4, jt], J6[5, jt] = p0, p1, p2
        th = q[qidx[jt]]
        if abs(th) < SINCOS_LIMIT:
            s, c = _sincos(th)
        else:
            s, c = math.sin(th), math.cos(th)
        r00, r01 = c * r00 + s * r01, -s * r00 + c * r01
        r10, r11 = c * r10 + s * r11, -s * r10 + c * r11
        r20, r21 = c * r20 + s * r21, -s * r20 + c * r21
        r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2 = _post_multiply(
            post, jt, r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2)
    R[0, 0], R[0, 1], R[0, 2], p[0] = r00, r01, r02, p0
    R[1, 0], R[1, 1], R[1, 2], p[1] = r10, r11, r12, p1
    R[2, 0], R[2, 1], R[2, 2], p[2] = r20, r21, r22, p2
    if want:
        for jt in range(k):
            a0, a1, a2 = J6[0, jt], J6[1, jt], J6[2, jt]
            d0, d1, d2 = p0 - J6[3, jt], p1 - J6[4, jt], p2 - J6[5, jt]
            J6[3, jt] = a1 * d2 - a2 * d1
            J6[4, jt] = a2 * d0 - a0 * d2
            J6[5, jt] = a0 * d1 - a1 * d0


@njit(**_OPTS)
def _fk_block(pre, qidx, post, Q, b0, nb, T, J, want, W, SC, AO, off):
    """Poses T[b0:b0+nb] (and with ``want`` Jacobians J[b0:b0+nb], the chain's columns) of a block of
    nb <= _B configurations, structure of arrays: each loop runs over the block's configurations
    (SIMD lanes). W (12 _B,) holds the running rotation (row-major, 9 _B) and position (3 _B);
    SC (3 _B,) the sines, the cosines and the joint's angles (copied out of Q's strided column, so
    that the sincos loop vectorises; zero past nb); AO (6 k _B,) the joints' world axes and
    origins; off the columns of J off the chain (zeroed). J is written configuration by
    configuration (each one's 6 n numbers before the next one's)."""
    for r in range(3):
        for c in range(3):
            v = pre[r, c]
            for i in range(nb):
                W[(3 * r + c) * _B + i] = v
        v = pre[r, 3]
        for i in range(nb):
            W[(9 + r) * _B + i] = v
    k = qidx.shape[0]
    for jt in range(k):
        col = qidx[jt]
        for i in range(nb):
            SC[2 * _B + i] = Q[b0 + i, col]
        for i in range(_B):
            s, c = _sincos(SC[2 * _B + i])
            SC[i] = s
            SC[_B + i] = c
        for i in range(nb):
            th = SC[2 * _B + i]
            if not abs(th) < SINCOS_LIMIT:
                SC[i], SC[_B + i] = math.sin(th), math.cos(th)
        if want:
            base = 6 * jt * _B
            for d in range(3):
                for i in range(nb):
                    AO[base + d * _B + i] = W[(3 * d + 2) * _B + i]
                    AO[base + (3 + d) * _B + i] = W[(9 + d) * _B + i]
        P00, P01, P02, P03 = post[jt, 0, 0], post[jt, 0, 1], post[jt, 0, 2], post[jt, 0, 3]
        P10, P11, P12, P13 = post[jt, 1, 0], post[jt, 1, 1], post[jt, 1, 2], post[jt, 1, 3]
        P20, P21, P22, P23 = post[jt, 2, 0], post[jt, 2, 1], post[jt, 2, 2], post[jt, 2, 3]
        for r in range(3):
            for i in range(nb):
                s, c = SC[i], SC[_B + i]
                x0, x1, x2 = W[3 * r * _B + i], W[(3 * r + 1) * _B + i], W[(3 * r + 2) * _B + i]
                x0, x1 = c * x0 + s * x1, -s * x0 + c * x1
                W[(9 + r) * _B + i] = x0 * P03 + x1 * P13 + x2 * P23 + W[(9 + r) * _B + i]
                W[3 * r * _B + i] = x0 * P00 + x1 * P10 + x2 * P20
                W[(3 * r + 1) * _B + i] = x0 * P01 + x1 * P11 + x2 * P21
                W[(3 * r + 2) * _B + i] = x0 * P02 + x1 * P12 + x2 * P22
    for i in range(nb):
        m = b0 + i
        for r in range(3):
            T[m, r, 0] = W[3 * r * _B + i]
            T[m, r, 1] = W[(3 * r + 1) * _B + i]
            T[m, r, 2] = W[(3 * r + 2) * _B + i]
            T[m, r, 3] = W[(9 + r) * _B + i]
            T[m, 3, r] = 0.0
        T[m, 3, 3] = 1.0
    if want:
        for i in range(nb):
            m = b0 + i
            for c in off:
                for r in range(6):
                    J[m, r, c] = 0.0
            for jt in range(k):
                col = qidx[jt]
                base = 6 * jt * _B
                a0, a1, a2 = AO[base + i], AO[base + _B + i], AO[base + 2 * _B + i]
                d0 = W[9 * _B + i] - AO[base + 3 * _B + i]
                d1 = W[10 * _B + i] - AO[base + 4 * _B + i]
                d2 = W[11 * _B + i] - AO[base + 5 * _B + i]
                J[m, 0, col] = a0
                J[m, 1, col] = a1
                J[m, 2, col] = a2
                J[m, 3, col] = a1 * d2 - a2 * d1
                J[m, 4, col] = a2 * d0 - a0 * d2
                J[m, 5, col] = a0 * d1 - a1 * d0


@njit(cache=True, nogil=True, parallel=True)
def fk_jacobian_batch(pre, qidx, post, Q, T, J, want):
    """Poses T (m, 4, 4) and, with ``want``, Jacobians J (m, 6, n) (rows [ω; v]; zero columns for
    the joints off the chain) of the z-form chain for configurations Q (m, n), in blocks of _B
    configurations spread over numba's threads (the caller sets their number; one thread runs the
    blocks in order, the same numbers)."""
    m_all, n = Q.shape
    k = qidx.shape[0]
    nblk = (m_all + _B - 1) // _B
    on = np.zeros(n, np.bool_)
    for jt in range(k):
        on[qidx[jt]] = True
    off = np.flatnonzero(~on)
    for b in prange(nblk):
        b0 = b * _B
        nb = min(_B, m_all - b0)
        W = np.empty(12 * _B)
        SC = np.zeros(3 * _B)
        AO = np.empty(6 * k * _B)
        _fk_block(pre, qidx, post, Q, b0, nb, T, J, want, W, SC, AO, off)


# ---------------------------------------------------------------------------------- IK
@njit(**_INLINE)
def _chol_d(A, shift, L, d):
    """Cholesky factor L of A + shift I (lower, in place) and d (r,) the reciprocals of its diagonal
    (the solves multiply instead of divide); False when not positive definite."""
    r = A.shape[0]
    for i in range(r):
        for j in range(i + 1):
            s = A[i, j] + (shift if i == j else 0.0)
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
                d[i] = 1.0 / L[i, i]
            else:
                L[i, j] = s * d[j]
    return True


@njit(**_INLINE)
def _solve_d(L, d, b, y):
    """y = (L Lᵀ)⁻¹ b with d the reciprocals of L's diagonal (y may be b)."""
    r = L.shape[0]
    for i in range(r):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s * d[i]
    for i in range(r - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, r):
            s -= L[k, i] * y[k]
        y[i] = s * d[i]


@njit(**_INLINE)
def _inv_trace(L, d, x):
    """tr((L Lᵀ)⁻¹) = ‖L⁻¹‖_F² (x (r,) work space)."""
    r = L.shape[0]
    tr = 0.0
    for j in range(r):  # column j of L⁻¹
        x[j] = d[j]
        tr += x[j] * x[j]
        for i in range(j + 1, r):
            s = 0.0
            for k in range(j, i):
                s += L[i, k] * x[k]
            x[i] = -s * d[i]
            tr += x[i] * x[i]
    return tr


@njit(**_INLINE)
def _pivoted_cholesky(A, thr, C, dc, used, piv):
    """Rank ρ of the symmetric positive semi-definite A (r, r) by Cholesky with diagonal pivoting:
    at step j the row i left with the largest residual A_ii − Σ_k C[i, k]² (its squared distance
    from the span of the rows chosen before, in A's inner product) is chosen, while that residual
    exceeds thr. piv[j] (floats) is the row chosen at step j, C[i, j] the factor's entries (row i
    of the original order), dc[j] = 1 / C[piv[j], j]; used (r,) work space (1.0 once chosen).
    C[piv[:ρ], :ρ] is the lower Cholesky factor of A restricted to the rows and columns piv[:ρ]."""
    r = A.shape[0]
    for i in range(r):
        used[i] = 0.0
    rank = 0
    for j in range(r):
        best, bv = -1, thr
        for i in range(r):
            if used[i] == 0.0:
                s = A[i, i]
                for kk in range(j):
                    s -= C[i, kk] * C[i, kk]
                if s > bv:
                    best, bv = i, s
        if best < 0:
            break
        used[best] = 1.0
        piv[j] = best
        C[best, j] = math.sqrt(bv)
        dc[j] = 1.0 / C[best, j]
        for i in range(r):
            if used[i] == 0.0:
                s = A[i, best]
                for kk in range(j):
                    s -= C[i, kk] * C[best, kk]
                C[i, j] = s * dc[j]
        rank += 1
    return rank


@njit(**_OPTS)
def _ik_step_singular(Jf, qidx, free, e, nv, use_nv, lam2, thr, dq, A, L, d, y, V, B, w, t):
    """:func:`_ik_step` where A = Jf Jfᵀ is singular to rounding (σ_min² <= thr; typically joints at
    their limits left fewer free columns than rows, or dependent ones), with λ² > 0 from σ_min.

    dq = Jfᵀ (A + λ² I)⁻¹ e plus nv less its projection on the row space of Jf, Jfᵀ A⁺ Jf nv (the
    SVD reference's pseudo-inverse over σ > 1e-9: an eigenvalue of A that is 0 comes out of
    rounding near 1e-16 ‖A‖, so thr = max(1e-18, 1e-14 tr A) is the rank threshold here). The
    projection is computed with any generalised inverse G of A (A G A = A), since Jfᵀ G Jf is the
    orthogonal projector on the row space of Jf whichever G (Rao & Mitra 1971): the one of the
    Cholesky factorisation with diagonal pivoting (:func:`_pivoted_cholesky`), G = the inverse of
    A on its ρ independent pivot rows and columns, zero elsewhere — a few hundred flops where an
    eigendecomposition took thousands. Where the rank ρ equals the number k' of free columns
    (they are independent) that projection is all of nv's free chain part, so those joints get no
    null-space motion. False where λ² <= 0 (the caller runs :func:`damped_step`)."""
    r, k = Jf.shape
    if not lam2 > 0.0 or not _chol_d(A, lam2, L, d):
        return False
    _solve_d(L, d, e, y)
    independent = True
    if use_nv:
        kf = 0
        for j in range(k):
            if free[qidx[j]]:
                kf += 1
        used, piv = B[0], B[1]
        rank = _pivoted_cholesky(A, thr, V, w, used, piv)
        independent = rank == kf
        if not independent:  # y -= G Jf nv, G the inverse of A on the pivot rows (see above)
            for i in range(r):
                s = 0.0
                for j in range(k):
                    s += Jf[i, j] * nv[qidx[j]]
                t[i] = s
            z = B[2]
            for j in range(rank):  # forward: C_p z = t_p (C_p = V[piv, :rank], lower)
                s = t[int(piv[j])]
                for kk in range(j):
                    s -= V[int(piv[j]), kk] * z[kk]
                z[j] = s * w[j]
            for j in range(rank - 1, -1, -1):  # backward: C_pᵀ z' = z
                s = z[j]
                for kk in range(j + 1, rank):
                    s -= V[int(piv[kk]), j] * z[kk]
                z[j] = s * w[j]
            for j in range(rank):
                y[int(piv[j])] -= z[j]
    n = dq.shape[0]
    for c in range(n):
        dq[c] = nv[c] if use_nv else 0.0
    for j in range(k):
        s = 0.0
        for i in range(r):
            s += Jf[i, j] * y[i]
        c = qidx[j]
        dq[c] = s if (use_nv and independent) else dq[c] + s  # independent: no null-space part at free chain joints
    return True


@njit(**_INLINE)
def _ik_step(J6, r0, qidx, free, e, nv, use_nv, lambda_max, epsilon, scale, dq, Jf, A, L0, d0, L, d, y, b, V, B, w,
             t):
    """The damped step of :func:`damped_step` for the chain's columns only (J6 (6, k), rows r0: of
    the task, columns of joints not ``free`` zeroed): dq (n,) = Jfᵀ (A + λ² I)⁻¹ e + nv − Jfᵀ A⁻¹ Jf nv
    (nv (n,) already zero at joints that are not free; joints off the chain get nv).

    The same step as :func:`damped_step`, with less work: A = Jf Jfᵀ is factored first (L0); its
    ‖L0⁻¹‖_F² = tr(A⁻¹) = Σ 1/σ_i² bounds σ_min² >= 1/tr(A⁻¹), so where 1/tr(A⁻¹) > ε² the step is
    undamped without a second factorisation, and then the two solves are one, dq = nv + Jfᵀ A⁻¹
    (e − Jf nv); otherwise the Cholesky test of A − ε² I decides, and Newton's iteration for σ_min²
    (:func:`_smallest_eigenvalue`) starts from its first step, 1/tr(A⁻¹), and stops once a step is
    below 1e-6 μ (it converges quadratically: σ_min² to ~1e-12 relative, where a bound of 1e-15
    ran one or two Choleskys more for rounding-level changes), with L0 kept for the null-space
    solve; A singular to rounding (σ_min² at most thr, see there) goes to :func:`_ik_step_singular`.
    Returns False (dq not written) where λ² would be 0 with σ_min < ε (λ_max = 0) or ε² <= 1e-18:
    the caller runs :func:`damped_step`. V, B (r, r), w, t (r,) are work space."""
    r, k = Jf.shape
    for j in range(k):
        fc = free[qidx[j]]
        for i in range(r):
            Jf[i, j] = J6[r0 + i, j] if fc else 0.0
    for i in range(r):
        for jj in range(i + 1):
            s = 0.0
            for c in range(k):
                s += Jf[i, c] * Jf[jj, c]
            A[i, jj] = s
            A[jj, i] = s
    eps2 = epsilon * epsilon
    if not eps2 > 1e-18:
        return False
    trA = 0.0
    for i in range(r):
        trA += A[i, i]
    thr = max(1e-18, 1e-14 * trA)  # eigenvalues of A at or below: 0 to rounding (see _ik_step_singular)
    if not _chol_d(A, 0.0, L0, d0):  # A singular to rounding: σ_min = 0, λ² = scale λ_max²
        return _ik_step_singular(Jf, qidx, free, e, nv, use_nv, scale * lambda_max * lambda_max, thr, dq, A, L, d,
                                 y, V, B, w, t)
    tr = _inv_trace(L0, d0, y)
    if tr * eps2 < 1.0 or _chol_d(A, -eps2, L, d):  # every σ² > ε²: no damping, one solve
        for i in range(r):
            s = e[i]
            if use_nv:
                for j in range(k):
                    s -= Jf[i, j] * nv[qidx[j]]
            b[i] = s
        _solve_d(L0, d0, b, y)
    else:
        mu = 1.0 / tr  # Newton's first step on det(A − μ I) from μ = 0 (see _smallest_eigenvalue)
        for _it in range(100):
            if not _chol_d(A, -mu, L, d):
                break
            step = 1.0 / _inv_trace(L, d, y)
            mu += step
            if step <= 1e-6 * mu:  # quadratic: the error left is ~step² Σ_{i>1} 1/(λ_i − μ), ~1e-12 μ
                break
        emin = mu
        lam2 = scale * (1.0 - emin / eps2) * lambda_max * lambda_max
        if not lam2 > 0.0:
            return False
        if emin <= thr:
            return _ik_step_singular(Jf, qidx, free, e, nv, use_nv, lam2, thr, dq, A, L, d, y, V, B, w, t)
        if not _chol_d(A, lam2, L, d):
            return False
        _solve_d(L, d, e, y)
        if use_nv:
            for i in range(r):
                s = 0.0
                for j in range(k):
                    s += Jf[i, j] * nv[qidx[j]]
                b[i] = s
            _solve_d(L0, d0, b, b)
            for i in range(r):
                y[i] -= b[i]
    n = dq.shape[0]
    for c in range(n):
        dq[c] = nv[c] if use_nv else 0.0
    for j in range(k):
        s = 0.0
        for i in range(r):
            s += Jf[i, j] * y[i]
        dq[qidx[j]] += s
    return True


@njit(**_INLINE)
def _masked_jacobian(J6, r0, qidx, free, Jg):
    """Jg (r, n) = the rows r0: of J6 (6, k) at the configuration columns qidx (k,) of the joints
    that are ``free`` (n,) of bool, zero elsewhere (the joints at their limits leave the step)."""
    r, n = Jg.shape
    for c in range(n):
        for i in range(r):
            Jg[i, c] = 0.0
    for j in range(qidx.shape[0]):
        if free[qidx[j]]:
            for i in range(r):
                Jg[i, qidx[j]] = J6[r0 + i, j]


@njit(**_INLINE)
def _drop_outward(q, dq, h, lo, hi, free, nv, q_new):
    """q_new (n,) = q + h dq; the free joints that it takes past a limit (lo, hi (n,)) while dq
    pushes outward are no longer ``free`` and their nv (n,) is zeroed. True when any was dropped."""
    any_out = False
    for c in range(q.shape[0]):
        q_new[c] = q[c] + h * dq[c]
        out = (q_new[c] < lo[c] and dq[c] < 0) or (q_new[c] > hi[c] and dq[c] > 0)
        if out and free[c]:
            any_out = True
            free[c] = False
            nv[c] = 0.0
    return any_out


@njit(**_OPTS)
def limit_aware_velocity(J6, e, orientation, q, lo, hi, dt, lambda_max, epsilon, nv, use_nv, inv_vlim,
                         limit_velocity):
    """The controller's damped step (:func:`damped_velocity`, then velocity limits by uniform scaling
    as :func:`dls_velocity_step`) made joint-limit aware as the IK's clamping loop (:func:`ik_attempt`).

    Each pass solves the damped step on the columns of the free joints (nv zeroed at the others),
    zeroes the step of the joints that are not free and scales it to the velocity limits; the free
    joints that q + dt dq would take past a limit while dq pushes outward (a joint at its limit, or
    within dt |q̇| of it) are dropped and the step is solved again, at most n passes (after the
    last one the joints dropped there get no motion too). Without such a joint the first pass is
    returned: the numbers of :func:`damped_velocity` and the scaling, bit for bit.
    Numpy reference: :func:`robots.ik_reference.limit_aware_velocity_reference`.

    Parameters
    ----------
    J6 : ndarray (6, n)
        The Jacobian, rows [ω; v] (:func:`fk_jacobian_one`); its last three rows without ``orientation``.
    e : ndarray (3,) or (6,)
        The task velocity (the twist [ω; v] with ``orientation``).
    orientation : bool
    q, lo, hi : ndarray (n,)
        The configuration the step is integrated from (the controller's reference q_d) and the limits.
    dt : float
        The control period [s].
    lambda_max, epsilon, nv, use_nv
        As :func:`damped_step` (nv (n,), the null-space vector, read only).
    inv_vlim : ndarray (n,)
        Reciprocal velocity limits, used when ``limit_velocity``.
    limit_velocity : bool

    Returns
    -------
    ndarray (n,)
        The joint velocities; none takes its joint past a limit in dt.
    """
    n = J6.shape[1]
    r = 6 if orientation else 3
    Jg = np.empty((r, n))
    cols = np.arange(n)
    free = np.ones(n, np.bool_)
    nvf = nv.copy()
    dq = np.empty(n)
    q_new = np.empty(n)
    work = np.empty((5, r, r))
    settled = False
    for _pass in range(n):
        _masked_jacobian(J6, 6 - r, cols, free, Jg)
        damped_step(Jg, e, lambda_max, epsilon, nvf, use_nv, 1.0, dq, work)
        for c in range(n):
            if not free[c]:
                dq[c] = 0.0
        if limit_velocity:
            _scale_to_limits(dq, inv_vlim)
        if not _drop_outward(q, dq, dt, lo, hi, free, nvf, q_new):
            settled = True
            break
    if not settled:
        for c in range(n):
            if not free[c]:
                dq[c] = 0.0
    return dq


@njit(**_OPTS)
def ik_attempt(pre, qidx, post, p_t, R_t, use_rot, q_start, lo, hi, posture, null_gain, tol_pos,
               tol_rot, max_iter, lambda_max, epsilon, max_step, stall_iter, best_q, best_v):
    """One attempt of the DLS IK of :func:`robots.ik_reference.solve_reference` from ``q_start`` (clipped
    into [lo, hi]), on the z-form chain (pre, qidx, post; its joints distinct).

    ``best_q`` (n,) and ``best_v`` = [score, pos error, rot error, total iterations] (4,) carry the
    best iterate over the attempts (updated in place). Returns True when the tolerance was met.
    """
    n = q_start.shape[0]
    k = qidx.shape[0]
    r = 6 if use_rot else 3
    r0 = 6 - r
    rr = np.empty((5, r, r))  # a few allocations per attempt, views of them below
    A, L0, L, V, B = rr[0], rr[1], rr[2], rr[3], rr[4]
    vr = np.empty((7, r))
    d0, d, y, b, w, t, e = vr[0], vr[1], vr[2], vr[3], vr[4], vr[5], vr[6]
    vn = np.empty((5, n))
    q, nv, dq, q_new, nvg = vn[0], vn[1], vn[2], vn[3], vn[4]
    s3 = np.empty((5, 3))
    R, p, er_v = s3[0:3], s3[3], s3[4]
    J6 = np.empty((6, k))
    Jf = np.empty((r, k))
    Jg = np.empty((r, n))
    free = np.empty(n, np.bool_)
    work = rr  # damped_step's work space (A and the factors are recomputed at the next step)
    for c in range(n):
        v = q_start[c]
        q[c] = lo[c] if v < lo[c] else (hi[c] if v > hi[c] else v)
        nv[c] = 0.0
    use_nv = null_gain > 0
    attempt_best = np.inf
    since = 0
    for _it in range(max_iter):
        best_v[3] += 1.0
        _chain_pass_z(pre, qidx, post, q, R, p, J6, True)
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
        for c in range(n):
            free[c] = True
            nv[c] = null_gain * (posture[c] - q[c]) if use_nv else 0.0
        scale = min(1.0, score / 0.02)
        for _clamp in range(3):
            if not _ik_step(J6, r0, qidx, free, e, nv, use_nv, lambda_max, epsilon, scale, dq, Jf, A, L0, d0, L, d,
                            y, b, V, B, w, t):
                _masked_jacobian(J6, r0, qidx, free, Jg)  # the general step on the full (r, n) Jacobian
                for c in range(n):
                    nvg[c] = nv[c]
                damped_step(Jg, e, lambda_max, epsilon, nvg, use_nv, scale, dq, work)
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
            if not _drop_outward(q, dq, 1.0, lo, hi, free, nv, q_new):
                break
        for c in range(n):
            v = q_new[c]
            q[c] = lo[c] if v < lo[c] else (hi[c] if v > hi[c] else v)
    return False


@njit(cache=True, nogil=True, parallel=True)
def ik_batch(pre, qidx, post, P_t, R_t, use_rot, starts, lo, hi, posture, null_gain, tol_pos, tol_rot,
             max_iter, lambda_max, epsilon, max_step, stall_iter, best_q, best_v, success):
    """One attempt for each of m targets (P_t (m, 3), R_t (m, 3, 3)) from starts (m, n), postures (m, n);
    best_q (m, n), best_v (m, 4) and success (m,) as :func:`ik_attempt`'s, updated in place. The
    targets are spread over numba's threads (the caller sets their number; each target's iteration
    is the same as alone)."""
    for m in prange(P_t.shape[0]):
        success[m] = ik_attempt(pre, qidx, post, P_t[m], R_t[m], use_rot, starts[m], lo, hi, posture[m],
                                null_gain, tol_pos, tol_rot, max_iter, lambda_max, epsilon, max_step, stall_iter,
                                best_q[m], best_v[m])


@njit(**_OPTS)
def nearest_solved(P, R, use_rot, good, idx, rank, pick):
    """pick (f,) = for each target idx[i], the position in ``good`` of its ``rank``-th nearest target
    among ``good`` (0 the nearest; ties to the earlier one): the search of
    :func:`robots.ik_reference.neighbour_starts_reference`, distance ‖p − p'‖ + 0.1 √(3 − tr(R R'ᵀ))
    (positions only without ``use_rot``), P (m, 3), R (m, 3, 3), good (g,) with g > rank, idx (f,).

    A target whose position alone is farther than the current ``rank``-th distance is passed over
    without its square roots (most of them, once rank + 1 are held)."""
    kk = rank + 1
    bd = np.empty(kk)
    bj = np.empty(kk, np.int64)
    for i in range(idx.shape[0]):
        a = idx[i]
        p0, p1, p2 = P[a, 0], P[a, 1], P[a, 2]
        held = 0
        for jj in range(good.shape[0]):
            b = good[jj]
            x0, x1, x2 = p0 - P[b, 0], p1 - P[b, 1], p2 - P[b, 2]
            d2 = x0 * x0 + x1 * x1 + x2 * x2
            if held == kk and d2 > bd[kk - 1] * bd[kk - 1] * (1.0 + 1e-12):
                continue
            d = math.sqrt(d2)
            if use_rot:
                tr = 0.0
                for u in range(3):
                    for v in range(3):
                        tr += R[a, u, v] * R[b, u, v]
                d += 0.1 * math.sqrt(max(3.0 - tr, 0.0))
            if held == kk and not d < bd[kk - 1]:
                continue
            pos = held if held < kk else kk - 1  # insertion, the list sorted by distance
            while pos > 0 and d < bd[pos - 1]:
                bd[pos], bj[pos] = bd[pos - 1], bj[pos - 1]
                pos -= 1
            bd[pos], bj[pos] = d, jj
            if held < kk:
                held += 1
        pick[i] = bj[rank]


def call(kernel, parallel, *args):
    """``kernel(*args)`` for a kernel compiled with ``parallel=True``: on numba's threads with
    ``parallel``, else on one thread (numba's thread count set to 1 for the call and restored).
    One compiled kernel serves both (numba's disk cache keys a function by its bytecode and
    signature, not by its ``parallel`` flag, so one Python function compiled twice would share,
    and corrupt, one cache entry)."""
    if parallel:
        return kernel(*args)
    old = numba.get_num_threads()
    if old == 1:
        return kernel(*args)
    numba.set_num_threads(1)
    try:
        return kernel(*args)
    finally:
        numba.set_num_threads(old)
