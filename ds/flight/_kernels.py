"""Compiled (numba) kernels of the flight models: the EKF transition's linearisation and
the tracker's measurement residual and quaternion renormalisation.

Private: :mod:`ds.flight.linearization` is the public module; it holds a plain numpy
reference of every kernel here (the same algorithm, written to be read), and
tests/test_flight.py checks that kernel and reference agree on random inputs. The kernels
are cached on disk: the first call in a fresh environment compiles them (about a second).

:func:`midpoint_rollout` is the compiled single-trajectory path of the explicit midpoint rule
(:func:`ds.flight.integration.integrate_midpoint`, its numpy reference, and
:func:`~ds.flight.integration.integrate_midpoint_scalar`, the float path it follows operation
for operation), :func:`ab2_rollout` that of the two-step Adams-Bashforth rule (one model
evaluation per step instead of two; its float path :func:`~ds.flight.integration.integrate_ab2_scalar`):
the regressor enters as a compiled function ``predict_one(u, params) -> y``
(:meth:`ds.flight.regressors.FlightRegressor.compiled_predict_one`), bound once per function and
rule by :func:`rollout_for` (a dispatcher passed as an argument is typed anew at every call,
about 50 µs). A function argument is not cached on disk by numba (and a cached kernel would not
see a change in a function of another file), so it is compiled once per process and regressor
kernel (a few seconds).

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
           "pose_residual", "normalize_quaternion", "midpoint_rollout", "ab2_rollout", "rollout_for"]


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


@numba.njit
def _acceleration(q, v, w, c, standardized, predict_one, params, acc):
    """``acc`` (6,) <- (p̈, ω̇) of one state: quaternion q (4,) (normalised here), ṗ v (3,), ω w (3,);
    the arithmetic of :meth:`ds.flight.model.FlightDynamics._acc_floats`, in the same order."""
    n = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    qw, qx, qy, qz = q[0] * n, q[1] * n, q[2] * n, q[3] * n
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    u = np.empty(6)
    u[0] = r00 * v[0] + r10 * v[1] + r20 * v[2]
    u[1] = r01 * v[0] + r11 * v[1] + r21 * v[2]
    u[2] = r02 * v[0] + r12 * v[1] + r22 * v[2]
    u[3], u[4], u[5] = w[0], w[1], w[2]
    if standardized:   # standardised and clipped to the training range
        for b in range(6):
            u[b] = min(max((u[b] - c[b]) / c[6 + b], c[12 + b]), c[18 + b])
        y = predict_one(u, params) * c[30:36] + c[24:30]
    else:              # physical units
        y = predict_one(u, params)
    acc[0] = c[36] + r00 * y[0] + r01 * y[1] + r02 * y[2]
    acc[1] = c[37] + r10 * y[0] + r11 * y[1] + r12 * y[2]
    acc[2] = c[38] + r20 * y[0] + r21 * y[1] + r22 * y[2]
    acc[3], acc[4], acc[5] = y[3], y[4], y[5]


@numba.njit
def _multiply_exp(q, a, b, cc, out):
    """``out`` (4,) <- q ⊗ exp((a, b, cc)) (:func:`probmp.rotations.quat_multiply_exp_scalar`)."""
    theta = math.sqrt(a * a + b * b + cc * cc)
    k = math.sin(0.5 * theta) / theta if theta > 1e-8 else 0.5
    ew, ex, ey, ez = math.cos(0.5 * theta), k * a, k * b, k * cc
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = w * ew - x * ex - y * ey - z * ez
    out[1] = w * ex + x * ew + y * ez - z * ey
    out[2] = w * ey - x * ez + y * ew + z * ex
    out[3] = w * ez + x * ey - y * ex + z * ew


@numba.njit
def _normalize4(q):
    n = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] *= n


@numba.njit
def _midpoint_step(p, q, v, w, dt, c, standardized, predict_one, params, a, a2, qm, vm, wm):
    """One explicit midpoint step of the state (p, q, v, w) in place, q not renormalised; ``a`` (6,) is left
    holding the acceleration at the step's start, ``a2``, ``qm``, ``vm``, ``wm`` the midpoint's (work arrays)."""
    h = 0.5 * dt
    _acceleration(q, v, w, c, standardized, predict_one, params, a)
    _multiply_exp(q, h * w[0], h * w[1], h * w[2], qm)
    for j in range(3):
        vm[j] = v[j] + h * a[j]
        wm[j] = w[j] + h * a[3 + j]
    _acceleration(qm, vm, wm, c, standardized, predict_one, params, a2)
    for j in range(3):
        p[j] = p[j] + dt * vm[j]
    _multiply_exp(q, dt * wm[0], dt * wm[1], dt * wm[2], q)
    for j in range(3):
        v[j] = v[j] + dt * a2[j]
        w[j] = w[j] + dt * a2[3 + j]


@numba.njit
def midpoint_rollout(x0, dt, n_steps, c, standardized, predict_one, params):
    """The explicit midpoint rule from one state x0 (13,): states (n_steps + 1, 13), quaternions
    renormalised after every step (:func:`ds.flight.integration.integrate_midpoint_scalar`).

    ``c`` (39,) the model's packed constants, ``standardized`` whether the regressor sees
    standardised clipped inputs (outputs destandardised), ``predict_one(u (6,), params) -> y (6,)``
    the regressor. A non-finite state propagates (the caller checks the result).
    """
    out = np.empty((n_steps + 1, 13))
    p, q, v, w = x0[0:3].copy(), x0[3:7].copy(), x0[7:10].copy(), x0[10:13].copy()
    _normalize4(q)
    qm, vm, wm = np.empty(4), np.empty(3), np.empty(3)
    a, a2 = np.empty(6), np.empty(6)
    out[0, 0:3], out[0, 3:7], out[0, 7:10], out[0, 10:13] = p, q, v, w
    for i in range(n_steps):
        _midpoint_step(p, q, v, w, dt, c, standardized, predict_one, params, a, a2, qm, vm, wm)
        _normalize4(q)
        out[i + 1, 0:3], out[i + 1, 3:7], out[i + 1, 7:10], out[i + 1, 10:13] = p, q, v, w
    return out


@numba.njit
def ab2_rollout(x0, dt, n_steps, c, standardized, predict_one, params):
    """The two-step Adams-Bashforth rule from one state x0 (13,), started by a midpoint step: states
    (n_steps + 1, 13), quaternions renormalised after every step
    (:func:`ds.flight.integration.integrate_ab2_scalar`, operation for operation); the arguments as
    :func:`midpoint_rollout`'s. One model evaluation per step after the first."""
    out = np.empty((n_steps + 1, 13))
    p, q, v, w = x0[0:3].copy(), x0[3:7].copy(), x0[7:10].copy(), x0[10:13].copy()
    _normalize4(q)
    qm, vm, wm = np.empty(4), np.empty(3), np.empty(3)
    a, a2, ap = np.empty(6), np.empty(6), np.empty(6)
    vp, wp = np.empty(3), np.empty(3)
    c1, c0 = 1.5 * dt, 0.5 * dt
    out[0, 0:3], out[0, 3:7], out[0, 7:10], out[0, 10:13] = p, q, v, w
    for i in range(n_steps):
        vp[:], wp[:] = v, w
        if i == 0:      # the start-up midpoint step (a: the acceleration at its start)
            _midpoint_step(p, q, v, w, dt, c, standardized, predict_one, params, a, a2, qm, vm, wm)
        else:           # (vm, wm: the previous step's v, w)
            _acceleration(q, v, w, c, standardized, predict_one, params, a)
            for j in range(3):
                p[j] = p[j] + c1 * vp[j] - c0 * vm[j]
            _multiply_exp(q, c1 * wp[0] - c0 * wm[0], c1 * wp[1] - c0 * wm[1], c1 * wp[2] - c0 * wm[2], q)
            for j in range(3):
                v[j] = vp[j] + c1 * a[j] - c0 * ap[j]
                w[j] = wp[j] + c1 * a[3 + j] - c0 * ap[3 + j]
        _normalize4(q)
        vm[:], wm[:], ap[:] = vp, wp, a
        out[i + 1, 0:3], out[i + 1, 3:7], out[i + 1, 7:10], out[i + 1, 10:13] = p, q, v, w
    return out


_BOUND = {}


def rollout_for(predict_one, method="midpoint"):
    """:func:`midpoint_rollout` (``method="midpoint"``) or :func:`ab2_rollout` (``"ab2"``) with the regressor
    function ``predict_one`` bound: ``rollout(x0, dt, n_steps, c, standardized, params)``, compiled once
    per process, rule and function."""
    rollout = _BOUND.get((predict_one, method))
    if rollout is None:
        if method == "midpoint":
            @numba.njit
            def rollout(x0, dt, n_steps, c, standardized, params):
                return midpoint_rollout(x0, dt, n_steps, c, standardized, predict_one, params)
        elif method == "ab2":
            @numba.njit
            def rollout(x0, dt, n_steps, c, standardized, params):
                return ab2_rollout(x0, dt, n_steps, c, standardized, predict_one, params)
        else:
            raise ValueError(f"method must be 'midpoint' or 'ab2', got {method!r}")
        _BOUND[(predict_one, method)] = rollout
    return rollout
