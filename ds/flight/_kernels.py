"""Compiled (numba) kernels of the flight models: the EKF transition's linearisation and
the tracker's measurement residual and quaternion renormalisation.

Private: :mod:`ds.flight.linearization` is the public module; it holds a plain numpy
reference of every kernel here (the same algorithm, written to be read), and
tests/test_flight.py checks that kernel and reference agree on random inputs. The kernels
are cached on disk: the first call in a fresh environment compiles them (about a second).

The model kernels take the model's constants packed into one array ``c`` (39,)
(:meth:`ds.flight.features.FeatureScaling.packed`): u_mean ``c[0:6]``, u_scale ``c[6:12]``,
u_low ``c[12:18]``, u_high ``c[18:24]``, y_mean ``c[24:30]``, y_scale ``c[30:36]``,
gravity ``c[36:39]``; and the rotation coefficients ``B`` (4, 4, 3, 3)
(:data:`ds.flight.features.ROTATION_COEFFICIENTS`).
"""

import math

import numba
import numpy as np

__all__ = ["features_one", "model_input", "model_linearization", "euler_linearization",
           "pose_residual", "normalize_quaternion"]


@numba.njit(cache=True)
def features_one(x, c, B):
    """q̂ (4,), |q|, R(q̂) (3, 3), standardised inputs u_n (6,) and u_n clipped (6,)."""
    nq = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    qh = x[3:7] / nq
    R = np.zeros((3, 3))
    for k in range(4):
        for j in range(4):
            qq = qh[k] * qh[j]
            for a in range(3):
                for b in range(3):
                    R[a, b] += qq * B[k, j, a, b]
    un = np.empty(6)
    uc = np.empty(6)
    for b in range(6):
        u = R[0, b] * x[7] + R[1, b] * x[8] + R[2, b] * x[9] if b < 3 else x[7 + b]  # (Rᵀ ṗ, ω)
        un[b] = (u - c[b]) / c[6 + b]
        uc[b] = min(max(un[b], c[12 + b]), c[18 + b])
    return qh, nq, R, un, uc


@numba.njit(cache=True)
def model_input(x, c, B):
    """The regressor's input of a state (13,): clipped standardised features (6,)."""
    return features_one(x, c, B)[4]


@numba.njit(cache=True)
def model_linearization(x, dt, yn, Jn, c, B):
    """Symplectic Euler step of a state (13,) under a flight model and its Jacobian
    (13, 13), given the (standardised) regressor output ``yn`` (6,) and its Jacobian
    ``Jn`` (6, 6) at :func:`model_input` of the state.

    ``f = (g + R y_p(u), y_ω(u))``, ``u = (Rᵀ ṗ, ω)``, ``R = R(q̂)``, ``q̂ = q / |q|``;
    inputs clipped to the training range have zero slope.
    """
    qh, nq, R, un, uc = features_one(x, c, B)
    y = np.empty(6)
    K = np.empty((6, 6))                     # dy/du (original units)
    for o in range(6):
        y[o] = yn[o] * c[30 + o] + c[24 + o]
        for i in range(6):
            K[o, i] = Jn[o, i] * c[30 + o] / c[6 + i] if uc[i] == un[i] else 0.0
    dR = np.zeros((4, 3, 3))                 # ∂R/∂q̂_k
    for k in range(4):
        for j in range(4):
            for a in range(3):
                for b in range(3):
                    dR[k, a, b] += 2.0 * qh[j] * B[k, j, a, b]
    G = np.zeros((6, 10))                    # ∂u/∂(q̂, ṗ, ω)
    for b in range(3):
        for k in range(4):
            G[b, k] = dR[k, 0, b] * x[7] + dR[k, 1, b] * x[8] + dR[k, 2, b] * x[9]
        for a in range(3):
            G[b, 4 + a] = R[a, b]
        G[3 + b, 7 + b] = 1.0
    KG = np.zeros((6, 10))                   # K G
    for o in range(6):
        for i in range(6):
            if K[o, i] != 0.0:
                for m in range(10):
                    KG[o, m] += K[o, i] * G[i, m]
    A = np.zeros((6, 10))                    # ∂(p̈, ω̇)/∂(q̂, ṗ, ω), then ∂/∂(q, ṗ, ω)
    acc = np.empty(6)
    for a in range(3):
        acc[a] = c[36 + a] + R[a, 0] * y[0] + R[a, 1] * y[1] + R[a, 2] * y[2]
        acc[3 + a] = y[3 + a]
        for m in range(10):
            A[a, m] = R[a, 0] * KG[0, m] + R[a, 1] * KG[1, m] + R[a, 2] * KG[2, m]
            A[3 + a, m] = KG[3 + a, m]
        for k in range(4):                   # ∂(R y_p)/∂q̂ at fixed y
            A[a, k] += dR[k, a, 0] * y[0] + dR[k, a, 1] * y[1] + dR[k, a, 2] * y[2]
    for o in range(6):                       # q̂ = q / |q|: ∂q̂/∂q = (I - q̂ q̂ᵀ) / |q|
        s = A[o, 0] * qh[0] + A[o, 1] * qh[1] + A[o, 2] * qh[2] + A[o, 3] * qh[3]
        for k in range(4):
            A[o, k] = (A[o, k] - s * qh[k]) / nq
    return euler_linearization(x, dt, acc, A)


@numba.njit(cache=True)
def euler_linearization(x, dt, acc, A):
    """Symplectic Euler step on R³ x SO(3) of a state (13,) with accelerations
    ``acc = (p̈, ω̇)`` (6,) and their Jacobian ``A`` (6, 10) with respect to
    (q, ṗ, ω): the next state (13,) (quaternion not renormalised) and the step's
    Jacobian (13, 13).

    ``v' = v + dt p̈``, ``ω' = ω + dt ω̇``, ``p' = p + dt v'``, ``q' = q ⊗ exp(dt ω')``.
    """
    F = np.zeros((13, 13))
    x_next = np.empty(13)
    for i in range(3):
        F[i, i] = 1.0
    for r in range(6):                       # (v', ω')
        x_next[7 + r] = x[7 + r] + dt * acc[r]
        F[7 + r, 7 + r] = 1.0
        for m in range(10):
            F[7 + r, 3 + m] += dt * A[r, m]
    for r in range(3):                       # p'
        x_next[r] = x[r] + dt * x_next[7 + r]
        for m in range(10):
            F[r, 3 + m] = dt * F[7 + r, 3 + m]
    # e = exp(φ), φ = dt ω', and dt ∂e/∂φ
    p0, p1, p2 = dt * x_next[10], dt * x_next[11], dt * x_next[12]
    theta = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    half = 0.5 * theta
    s = math.sin(half) / theta if theta > 1e-8 else 0.5  # as probmp.rotations.quat_exp
    # (d/dθ sin(θ/2)/θ) / θ, by its series where the closed form cancels
    c2 = (0.5 * math.cos(half) - s) / (theta * theta) if theta > 1e-3 else -1.0 / 24.0 + theta * theta / 960.0
    e = np.array([math.cos(half), s * p0, s * p1, s * p2])
    phi = np.array([p0, p1, p2])
    De = np.empty((4, 3))
    for b in range(3):
        De[0, b] = -0.5 * dt * s * phi[b]
        for a in range(3):
            De[1 + a, b] = c2 * dt * phi[a] * phi[b]
        De[1 + b, b] += s * dt
    w, qx, qy, qz = x[3], x[4], x[5], x[6]
    L = np.array([[w, -qx, -qy, -qz],        # q ⊗ e = L(q) e
                  [qx, w, -qz, qy],
                  [qy, qz, w, -qx],
                  [qz, -qy, qx, w]])
    ew, ex, ey, ez = e[0], e[1], e[2], e[3]
    Me = np.array([[ew, -ex, -ey, -ez],      # q ⊗ e = M(e) q
                   [ex, ew, ez, -ey],
                   [ey, -ez, ew, ex],
                   [ez, ey, -ex, ew]])
    LD = np.zeros((4, 3))                    # L(q) dt ∂e/∂φ
    for r in range(4):
        x_next[3 + r] = L[r, 0] * ew + L[r, 1] * ex + L[r, 2] * ey + L[r, 3] * ez
        for b in range(3):
            for k in range(4):
                LD[r, b] += L[r, k] * De[k, b]
    for r in range(4):                       # ∂q'/∂(q, ṗ, ω) = L(q) dt ∂e/∂φ ∂ω'/∂(…) + [M(e), 0]
        for m in range(10):
            F[3 + r, 3 + m] = LD[r, 0] * F[10, 3 + m] + LD[r, 1] * F[11, 3 + m] + LD[r, 2] * F[12, 3 + m]
        for k in range(4):
            F[3 + r, 3 + k] += Me[r, k]
    return x_next, F


@numba.njit(cache=True)
def pose_residual(z, z_pred):
    """Measurement residual (7,) of a frame z (7,) = (position, quaternion): the
    quaternion part with the measured quaternion's sign closest to the prediction."""
    y = z - z_pred
    if z[3] * z_pred[3] + z[4] * z_pred[4] + z[5] * z_pred[5] + z[6] * z_pred[6] < 0:
        for i in range(3, 7):
            y[i] = -z[i] - z_pred[i]
    return y


@numba.njit(cache=True)
def normalize_quaternion(x):
    """Copy of a state (13,) with its quaternion normalised."""
    x = x.copy()
    n = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] /= n
    return x
