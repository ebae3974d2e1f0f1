"""Learned free-flight dynamics ξ̈ = f(ξ, ξ̇) of thrown objects, and a tracker.

State
-----
ξ is the pose of the point of interest (the grasp point): its position ``p`` and the
object's orientation as a unit quaternion ``q`` (object -> world, ``(w, x, y, z)``).
Orientation lives on SO(3), so its "derivative" in ξ̇ is the angular velocity ω in
the object frame (``q̇ = ½ q ⊗ (0, ω)``) and its "second derivative" in ξ̈ is ω̇. A
state vector is 13 numbers::

    x = (p (3), q (4), ṗ (3), ω (3))

Quaternions have no wrap-around (unlike Euler angles or rotation vectors, which
jump at ±π and a spinning hammer turns several times in flight), and the grasp
point's acceleration is a smooth function of (q, ṗ, ω): for a rigid body
``p̈ = c̈ + ω̇ × r + ω × (ω × r)`` (in the object frame) and ω̇ follows Euler's
equations — so ξ must hold the orientation and ξ̇ the angular velocity for a
learned model to predict the cycloid that a grasp point away from the centre of
mass traces. Gravity-only ballistics of the grasp point cannot.

Features (what the regressors learn)
------------------------------------
The learned part is expressed in the object frame, which makes it invariant to
translation (f never sees ``p``) and to the heading of the throw::

    inputs  u = (Rᵀ ṗ, ω)                 (6)
    outputs y = (Rᵀ (p̈ - g), ω̇)         (6)
    f(ξ, ξ̇) = (g + R y_p(u), y_ω(u))

with ``R = R(q)`` and the known gravity ``g`` (the same for every object; learning it
would only add error). Orientation-dependent drag, the centripetal and Euler
accelerations of the grasp point and Euler's equations are all functions of ``u``.

Regressors: ``"gmr"`` (probmp's GaussianMixture), ``"gpr"`` (scikit-learn
Gaussian-process regression), ``"svr"`` (scikit-learn SVR, one per output),
``"lwpr"`` (probmp.regression.lwpr), ``"esn"`` (an echo-state network used as a static regressor,
probmp.regression.esn); the original study (Kim, Shukla & Billard) compared genetic
programming as its fifth method, not Gaussian processes. Physical baselines:
``"ballistic"`` (``p̈ = g``, ω̇ = 0) and ``"drag"`` (``p̈ = g - k |ṗ| ṗ`` with ``k``
fitted by least squares, ω̇ = 0).

Training data are mocap frames; velocities and accelerations are Savitzky-Golay
derivatives of positions and quaternions (ω = 2 vec(q̄ ⊗ q̇), ω̇ = 2 vec(q̄ ⊗ q̈)).
Trajectories are integrated with the explicit midpoint rule on R³ x SO(3)
(``q ← q ⊗ exp(ω_mid dt)``) or, at half the cost, the two-step Adams-Bashforth rule,
vectorised over start states. The EKF's transition is one symplectic Euler step at
the sensor rate; its Jacobian is analytic (the regressor's input Jacobian — analytic
for the ESN, central differences in its 6 inputs otherwise — chained with the feature
map and the step), computed by numba-compiled kernels (cached on disk: the first call
in a fresh environment compiles them, about a second).
Query inputs are clipped to the range of the training inputs.
"""

from __future__ import annotations

import logging
import math
import time

import numba
import numpy as np
from scipy.signal import savgol_filter

from probmp import io
from probmp.filtering import FactorGraphEKF
from probmp.validation import check_array, check_int, check_positive, check_random_state
from ds.throws import GRAVITY, quat_angle, quat_exp, quat_log, quat_multiply, quat_normalize, quat_to_matrix

__all__ = ["FlightDynamics", "FlightTracker", "REGRESSORS", "estimate_derivatives", "flight_errors", "evaluate_predictions"]

logger = logging.getLogger(__name__)

STATE_DIM = 13
P, Q, V, W = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13)


def _rotation_coefficients():
    """Symmetric coefficients ``B (4, 4, 3, 3)`` of the homogeneous quadratic form
    ``quat_to_matrix(q) = Σ_kj q_k q_j B_kj`` (polarisation of the public function), so
    ``∂R/∂q_k = 2 Σ_j q_j B_kj``."""
    E = np.eye(4)
    return np.array([[(quat_to_matrix(E[k] + E[j]) - quat_to_matrix(E[k] - E[j])) / 4 for j in range(4)] for k in range(4)])


_B = _rotation_coefficients()

# Compiled linearisation of the EKF transition (one symplectic Euler step). A learned
# model's linearisation is three compiled calls: _model_input (the clipped standardised
# regressor input of a state), the regressor's (y, dy/du) at it (compiled for the ESN,
# central differences for the others) and _learned_linearization (the chain rule
# through the regressor, the feature map, the quaternion normalisation, the clipping and
# the step). The kernels take the model's constants packed into one array (see
# FlightDynamics._prepare): u_mean, u_scale, u_low, u_high, y_mean, y_scale (6 each),
# gravity (3).


@numba.njit(cache=True)
def _features_one(x, c, B):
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
def _model_input(x, c, B):
    """The regressor's input of a state (13,): clipped standardised features (6,)."""
    return _features_one(x, c, B)[4]


@numba.njit(cache=True)
def _learned_linearization(x, dt, yn, Jn, c, B):
    """Symplectic Euler step of a state (13,) under a learned model and its Jacobian
    (13, 13), given the standardised regressor output ``yn`` (6,) and its Jacobian
    ``Jn`` (6, 6) at :func:`_model_input` of the state.

    ``f = (g + R y_p(u), y_ω(u))``, ``u = (Rᵀ ṗ, ω)``, ``R = R(q̂)``, ``q̂ = q / |q|``;
    inputs clipped to the training range have zero slope.
    """
    qh, nq, R, un, uc = _features_one(x, c, B)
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
    return _euler_linearization(x, dt, acc, A)


@numba.njit(cache=True)
def _euler_linearization(x, dt, acc, A):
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
    s = math.sin(half) / theta if theta > 1e-8 else 0.5  # as ds.throws.quat_exp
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


# --------------------------------------------------------------- derivatives
def estimate_derivatives(t, position, quaternion, window: int = 13, polyorder: int = 4):
    """Flight states and accelerations from mocap frames (Savitzky-Golay).

    Frames with NaN split the throw into segments; segments shorter than
    ``window`` are skipped and ``window // 2`` samples are dropped at each end of a
    segment (where the filter extrapolates).

    Parameters
    ----------
    t : array_like (T,)
        Uniformly spaced times, s.
    position : array_like (T, 3)
    quaternion : array_like (T, 4)
        Sign-continuous quaternions (NaN rows allowed for dropped frames).
    window : int
        Odd Savitzky-Golay window length, samples.
    polyorder : int

    Returns
    -------
    states : ndarray (n, 13)
        ``(p, q, ṗ, ω)``.
    accelerations : ndarray (n, 6)
        ``(p̈, ω̇)`` (world frame, object frame).
    """
    t = check_array(t, "t", ndim=1, min_rows=2)
    pos = check_array(position, "position", shape=(len(t), 3), finite=False)
    quat = check_array(quaternion, "quaternion", shape=(len(t), 4), finite=False)
    window = check_int(window, "window", minimum=3)
    if window % 2 == 0:
        raise ValueError(f"window must be odd, got {window!r}")
    polyorder = check_int(polyorder, "polyorder", minimum=2, maximum=window - 1)
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("t must be strictly increasing and uniformly spaced")
    dt = float(dt.mean())
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(quat), axis=1)
    states, accs = [], []
    half = window // 2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start < max(window, 2 * half + 1):
            continue
        seg = slice(start, stop)
        p = pos[seg]
        qq = quat[seg].copy()
        for i in range(1, len(qq)):  # enforce sign continuity within the segment
            if qq[i] @ qq[i - 1] < 0:
                qq[i] = -qq[i]
        sg = [savgol_filter(a, window, polyorder, deriv=d, delta=dt, axis=0) for a in (p, qq) for d in (0, 1, 2)]
        p0, p1, p2, q0, q1, q2 = sg
        qn = quat_normalize(q0)
        qc = qn * np.array([1.0, -1.0, -1.0, -1.0])
        omega = 2.0 * quat_multiply(qc, q1)[:, 1:]
        omega_dot = 2.0 * quat_multiply(qc, q2)[:, 1:]
        keep = slice(half, len(p) - half)
        states.append(np.concatenate([p0, qn, p1, omega], axis=1)[keep])
        accs.append(np.concatenate([p2, omega_dot], axis=1)[keep])
    if not states:
        return np.empty((0, STATE_DIM)), np.empty((0, 6))
    return np.vstack(states), np.vstack(accs)


def _features(states):
    """Object-frame inputs u = (Rᵀ ṗ, ω) (n, 6) and rotations R (n, 3, 3)."""
    R = quat_to_matrix(quat_normalize(states[:, Q]))
    v_body = np.einsum("nji,nj->ni", R, states[:, V])
    return np.concatenate([v_body, states[:, W]], axis=1), R


def _qnormalize(q):
    """Unit quaternion of a tuple of 4 floats."""
    n = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[0] * n, q[1] * n, q[2] * n, q[3] * n


def _qmul_exp(q, a, b, c):
    """``q ⊗ exp((a, b, c))`` in floats (as ds.throws.quat_multiply / quat_exp)."""
    theta = math.sqrt(a * a + b * b + c * c)
    k = math.sin(0.5 * theta) / theta if theta > 1e-8 else 0.5
    ew, ex, ey, ez = math.cos(0.5 * theta), k * a, k * b, k * c
    w, x, y, z = q
    return (w * ew - x * ex - y * ey - z * ez, w * ex + x * ew + y * ez - z * ey,
            w * ey - x * ez + y * ew + z * ex, w * ez + x * ey - y * ex + z * ew)


# ---------------------------------------------------------------- regressors
class _Regressor:
    """Adapter: fit(U, Y) on standardised data, predict(U) -> Y."""

    saveable = True
    #: adapters whose fitted state is one saveable model in ``self.model`` name its entry here
    model_key = None

    def __init__(self, random_state=None, **options):
        self.random_state = random_state
        self.options = options

    def predict_jac(self, U, eps: float = 1e-6):
        """Outputs (n, n_out) and Jacobians (n, n_out, n_in) (central differences,
        one batch of ``2 n_in n`` inputs plus the n inputs); adapters with an analytic
        Jacobian override this."""
        n, d = U.shape
        step = eps * np.eye(d)
        batch = np.concatenate([U, (U[:, None, :] + step).reshape(-1, d), (U[:, None, :] - step).reshape(-1, d)])
        Y = self.predict(batch)
        plus, minus = Y[n:n + n * d].reshape(n, d, -1), Y[n + n * d:].reshape(n, d, -1)
        return Y[:n], np.swapaxes((plus - minus) / (2 * eps), 1, 2)

    def predict_one(self, u):
        """:meth:`predict` of one input (6,) -> (6,)."""
        return self.predict(u[None])[0]

    def predict_jac_one(self, u):
        """:meth:`predict_jac` of one input (6,): ``(y (6,), J (6, 6))`` (C-contiguous,
        as the compiled linearisation takes them)."""
        Y, J = self.predict_jac(u[None])
        return np.ascontiguousarray(Y[0]), np.ascontiguousarray(J[0])

    def state(self):
        if self.model_key is None:
            raise NotImplementedError
        entry, arrays = io.pack(self.model, self.model_key)
        return {self.model_key: entry}, arrays

    @classmethod
    def from_state(cls, params, arrays):
        if cls.model_key is None:
            raise NotImplementedError
        self = cls()
        self.model = io.unpack(params[cls.model_key], arrays, cls.model_key)
        return self


class _GMR(_Regressor):
    def fit(self, U, Y):
        from probmp.gmm import GaussianMixture
        opts = {"n_components": 10, "reg_covar": 1e-4, "n_init": 1, "max_iter": 200} | self.options
        self.gmm = GaussianMixture(random_state=self.random_state, **opts).fit(np.hstack([U, Y]))
        self._in = np.arange(U.shape[1])
        self._out = np.arange(U.shape[1], U.shape[1] + Y.shape[1])
        return self

    def predict(self, U):
        return self.gmm.regress(U, self._in, self._out)

    def state(self):
        entry, arrays = io.pack(self.gmm, "gmm")
        return {"gmm": entry, "n_in": len(self._in), "n_out": len(self._out)}, arrays

    @classmethod
    def from_state(cls, params, arrays):
        self = cls()
        self.gmm = io.unpack(params["gmm"], arrays, "gmm")
        self._in = np.arange(params["n_in"])
        self._out = np.arange(params["n_in"], params["n_in"] + params["n_out"])
        return self


class _Subsampled(_Regressor):
    """Fit on at most ``max_samples`` random training samples."""

    def _subsample(self, U, Y, default):
        n_max = int(self.options.get("max_samples", default))
        if len(U) > n_max:
            idx = check_random_state(self.random_state).choice(len(U), n_max, replace=False)
            U, Y = U[idx], Y[idx]
        return U, Y


class _GPR(_Subsampled):
    saveable = False

    def fit(self, U, Y):
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
        U, Y = self._subsample(U, Y, 600)
        # start smooth (length scales ~3 std): from 1 std the optimiser can fall into the
        # "everything is noise" optimum on small subsets
        kernel = ConstantKernel(1.0, (1e-2, 1e2)) * RBF(np.full(U.shape[1], 3.0), (0.1, 1e3)) + WhiteKernel(1e-2, (1e-6, 1.0))
        seed = int(check_random_state(self.random_state).integers(2 ** 31))
        self.model = GaussianProcessRegressor(kernel, random_state=seed, n_restarts_optimizer=0).fit(U, Y)
        return self

    def predict(self, U):
        return self.model.predict(U)


class _SVR(_Subsampled):
    saveable = False

    def fit(self, U, Y):
        from sklearn.svm import SVR
        U, Y = self._subsample(U, Y, 1500)
        C = float(self.options.get("C", 10.0))
        eps = float(self.options.get("epsilon", 0.05))
        self.models = [SVR(C=C, epsilon=eps, gamma="scale").fit(U, Y[:, j]) for j in range(Y.shape[1])]
        return self

    def predict(self, U):
        return np.column_stack([m.predict(U) for m in self.models])


class _LWPR(_Subsampled):
    model_key = "lwpr"

    def fit(self, U, Y):
        from probmp.regression.lwpr import LWPR
        U, Y = self._subsample(U, Y, 3000)
        opts = {"init_D": 2.0, "w_gen": 0.2, "init_alpha": 100.0, "diag_only": True} | {
            k: v for k, v in self.options.items() if k not in ("n_epochs", "max_samples")}
        order = check_random_state(self.random_state).permutation(len(U))
        self.model = LWPR(U.shape[1], Y.shape[1], **opts)
        self.model.fit(U[order], Y[order], n_epochs=int(self.options.get("n_epochs", 2)))
        return self

    def predict(self, U):
        return self.model.predict(U)


class _ESN(_Regressor):
    model_key = "esn"

    def fit(self, U, Y):
        from probmp.regression.esn import EchoStateNetwork
        # small input weights keep tanh near its polynomial regime, which suits the
        # (mostly quadratic) rigid-body accelerations; two settling steps mix the
        # units through the recurrent weights
        opts = {"n_reservoir": 150, "spectral_radius": 0.9, "leak_rate": 1.0, "input_scaling": 0.1,
                "n_settle": 2, "ridge": 1e-7} | self.options
        self.model = EchoStateNetwork(mode="static", random_state=self.random_state, **opts).fit(U, Y)
        return self

    def predict(self, U):
        return self.model.evaluate_static(U)

    def predict_jac(self, U, eps=None):
        """Analytic: :meth:`probmp.regression.esn.EchoStateNetwork.jacobian` without its checks."""
        return self.model.evaluate_static(U, jacobian=True)

    def predict_jac_one(self, u):
        return self.model.evaluate_static_one(u)

    def predict_one(self, u):
        return self.model.evaluate_static_one(u, jacobian=False)


#: Learned regressors: name -> adapter class (adding one is one entry here).
REGRESSORS: dict[str, type] = {"gmr": _GMR, "gpr": _GPR, "svr": _SVR, "lwpr": _LWPR, "esn": _ESN}
_PHYSICAL = ("ballistic", "drag")


# ------------------------------------------------------------------ dynamics
@io.register
class FlightDynamics:
    """Second-order flight dynamics ξ̈ = f(ξ, ξ̇) of a thrown object's grasp point.

    Parameters
    ----------
    regressor : {"gmr", "gpr", "svr", "lwpr", "esn", "ballistic", "drag"}
    regressor_options : dict, optional
        Options of the regressor (e.g. ``{"n_components": 12}`` for GMR,
        ``{"max_samples": 400}`` for GPR/SVR, ``{"n_reservoir": 200}`` for ESN).
    window : int
        Savitzky-Golay window (samples) of the derivative estimates.
    polyorder : int
        Savitzky-Golay polynomial order.
    max_samples : int
        Training samples kept (random subset) after derivative estimation.
    random_state : None, int or Generator

    Attributes
    ----------
    regressor_ : object
        The fitted regressor adapter (learned models only).
    drag_ : float
        Fitted drag coefficient k of the ``"drag"`` model, 1/m.
    u_mean_, u_scale_, y_mean_, y_scale_ : ndarray (6,)
        Standardisation of the learned model's inputs and outputs.
    u_low_, u_high_ : ndarray (6,)
        Range of the standardised training inputs; queries are clipped to it
        (regressors extrapolate badly, and a filter must not run away with them).
    n_samples_ : int
        Training samples used.
    fit_time_ : float
        Seconds spent in ``fit``.
    """

    def __init__(self, regressor="gmr", regressor_options=None, window=13, polyorder=4,
                 max_samples=8000, random_state=None):
        self.regressor = regressor
        self.regressor_options = regressor_options
        self.window = window
        self.polyorder = polyorder
        self.max_samples = max_samples
        self.random_state = random_state

    # ---------------------------------------------------------------- fitting
    def _check_params(self):
        if self.regressor not in REGRESSORS and self.regressor not in _PHYSICAL:
            raise ValueError(f"regressor must be one of {sorted(REGRESSORS) + list(_PHYSICAL)}, got {self.regressor!r}")
        if self.regressor_options is not None and not isinstance(self.regressor_options, dict):
            raise TypeError(f"regressor_options must be a dict or None, got {type(self.regressor_options).__name__}")
        check_int(self.max_samples, "max_samples", minimum=10)

    def fit(self, throws):
        """Learn f from observed throws.

        Parameters
        ----------
        throws : list of objects with attributes ``t`` (T,), ``position`` (T, 3) and
            ``quaternion`` (T, 4) (e.g. :class:`ds.throws.Measurements`; NaN frames
            are allowed and split a throw), or of ``(t, position, quaternion)`` tuples.

        Returns
        -------
        self
        """
        start = time.perf_counter()
        self._check_params()
        if not isinstance(throws, (list, tuple)) or len(throws) == 0:
            raise ValueError("throws must be a non-empty list of throws")
        states, accs = [], []
        for i, th in enumerate(throws):
            if isinstance(th, tuple):
                if len(th) != 3:
                    raise ValueError(f"throws[{i}] must be (t, position, quaternion)")
                t, pos, quat = th
            elif all(hasattr(th, a) for a in ("t", "position", "quaternion")):
                t, pos, quat = th.t, th.position, th.quaternion
            else:
                raise TypeError(f"throws[{i}] must have t, position and quaternion, got {type(th).__name__}")
            s, a = estimate_derivatives(t, pos, quat, self.window, self.polyorder)
            states.append(s)
            accs.append(a)
        X = np.vstack(states)
        A = np.vstack(accs)
        if len(X) < 10:
            raise ValueError(f"throws hold only {len(X)} usable samples (need >= 10): are they longer than window={self.window}?")
        rng = check_random_state(self.random_state)
        if len(X) > self.max_samples:
            idx = rng.choice(len(X), int(self.max_samples), replace=False)
            X, A = X[idx], A[idx]
        self.n_samples_ = len(X)
        if self.regressor == "ballistic":
            pass
        elif self.regressor == "drag":
            v = X[:, V]
            basis = -np.linalg.norm(v, axis=1, keepdims=True) * v
            self.drag_ = float(max(0.0, np.sum(basis * (A[:, :3] - GRAVITY)) / np.sum(basis * basis)))
        else:
            U, R = _features(X)
            Y = np.concatenate([np.einsum("nji,nj->ni", R, A[:, :3] - GRAVITY), A[:, 3:]], axis=1)
            self.u_mean_, self.u_scale_ = U.mean(axis=0), U.std(axis=0) + 1e-9
            self.y_mean_, self.y_scale_ = Y.mean(axis=0), Y.std(axis=0) + 1e-9
            Un = (U - self.u_mean_) / self.u_scale_
            self.u_low_, self.u_high_ = Un.min(axis=0), Un.max(axis=0)
            adapter = REGRESSORS[self.regressor](random_state=rng, **(self.regressor_options or {}))
            self.regressor_ = adapter.fit((U - self.u_mean_) / self.u_scale_, (Y - self.y_mean_) / self.y_scale_)
        self._prepare()
        self.fitted_ = True
        self.fit_time_ = time.perf_counter() - start
        return self

    def _prepare(self):
        """Constants of the single-state paths, derived once from the fitted attributes."""
        self._gravity = tuple(GRAVITY.tolist())
        if self.regressor in REGRESSORS:
            # the constants of the compiled linearisation, packed (see _features_one)
            self._lin_consts = np.concatenate([self.u_mean_, self.u_scale_, self.u_low_, self.u_high_,
                                               self.y_mean_, self.y_scale_, GRAVITY]).astype(float)
            self._u_lists = tuple(a.tolist() for a in (self.u_mean_, self.u_scale_, self.u_low_, self.u_high_))

    def _check_fitted(self):
        if not getattr(self, "fitted_", False):
            raise ValueError("this FlightDynamics is not fitted yet: call fit first")

    # ------------------------------------------------------------- dynamics
    def _acceleration(self, states):
        """(p̈ world (n, 3), ω̇ object frame (n, 3)) of states (n, 13)."""
        return self._acc_parts(states[:, Q], states[:, V], states[:, W])

    def _acc_parts(self, q, v, w, unit=False):
        """Accelerations from quaternions (n, 4) (``unit``: already normalised),
        velocities (n, 3) and angular velocities (n, 3)."""
        n = len(q)
        if self.regressor == "ballistic":
            return np.broadcast_to(GRAVITY, (n, 3)), np.zeros((n, 3))
        if self.regressor == "drag":
            return GRAVITY - self.drag_ * np.sqrt(np.sum(v * v, axis=1, keepdims=True)) * v, np.zeros((n, 3))
        R = quat_to_matrix(q if unit else q / np.sqrt(np.sum(q * q, axis=1, keepdims=True)))
        U = np.concatenate([np.matmul(v[:, None, :], R)[:, 0], w], axis=1)  # (Rᵀ v, ω)
        # regressors extrapolate badly: inputs are clipped to the training range
        Un = np.clip((U - self.u_mean_) / self.u_scale_, self.u_low_, self.u_high_)
        Y = self.regressor_.predict(Un) * self.y_scale_ + self.y_mean_
        return GRAVITY + np.matmul(R, Y[:, :3, None])[:, :, 0], Y[:, 3:]

    def acceleration(self, state):
        """ξ̈ = f(ξ, ξ̇).

        Parameters
        ----------
        state : array_like (13,) or (n, 13)

        Returns
        -------
        ndarray (6,) or (n, 6)
            ``(p̈, ω̇)``: grasp-point acceleration (world) and angular acceleration (object frame).
        """
        self._check_fitted()
        x, single = self._check_state(state)
        a, wd = self._acceleration(x)
        out = np.concatenate([a, wd], axis=1)
        return out[0] if single else out

    def _check_state(self, state, name="state"):
        x = check_array(state, name)
        single = x.ndim == 1
        x = np.atleast_2d(x)
        if x.ndim != 2 or x.shape[1] != STATE_DIM:
            raise ValueError(f"{name} must have shape (13,) or (n, 13): (p, q, ṗ, ω), got {np.shape(state)}")
        if np.any(np.linalg.norm(x[:, Q], axis=1) < 1e-6):
            raise ValueError(f"{name} holds a zero quaternion")
        return x, single

    def _step(self, x, dt):
        """One explicit-midpoint step on R³ x SO(3) of states (n, 13) (not normalised)."""
        a, wd = self._acceleration(x)
        h = 0.5 * dt
        mid = np.empty_like(x)
        mid[:, P] = x[:, P] + h * x[:, V]
        mid[:, Q] = quat_multiply(x[:, Q], quat_exp(h * x[:, W]))
        mid[:, V] = x[:, V] + h * a
        mid[:, W] = x[:, W] + h * wd
        a2, wd2 = self._acceleration(mid)
        out = np.empty_like(x)
        out[:, P] = x[:, P] + dt * mid[:, V]
        out[:, Q] = quat_multiply(x[:, Q], quat_exp(dt * mid[:, W]))
        out[:, V] = x[:, V] + dt * a2
        out[:, W] = x[:, W] + dt * wd2
        return out

    def predict_trajectory(self, state, horizon: float, dt: float = 0.025, method: str = "midpoint"):
        """Integrate the flight from one or many states.

        Parameters
        ----------
        state : array_like (13,) or (n, 13)
        horizon : float
            s.
        dt : float
            Integration step, s.
        method : {"midpoint", "ab2"}
            Second-order schemes on R³ x SO(3) (``q ← q ⊗ exp(ω̃ dt)``): the explicit
            midpoint rule (two model evaluations per step) or the two-step
            Adams-Bashforth rule (one evaluation per step, started by a midpoint step;
            about half the cost). For a hammer spinning at up to 14 rad/s, at
            dt = 0.025 s the integration error at 0.5 s is ~7 mm (midpoint) and ~2 cm
            (ab2) in median, against a 1/480 s reference. A single state is
            integrated with scalar arithmetic for the rigid-body parts (the same
            schemes, equal to the batched path to rounding; about 4x faster for one
            trajectory, the catching use); several states with vectorised numpy.

        Returns
        -------
        t : ndarray (n_steps + 1,)
            Times from 0.
        states : ndarray (n_steps + 1, 13) or (n, n_steps + 1, 13)
        """
        self._check_fitted()
        x, single = self._check_state(state)
        horizon = check_positive(horizon, "horizon", strict=False)
        dt = check_positive(dt, "dt")
        if method not in ("ab2", "midpoint"):
            raise ValueError(f"method must be 'ab2' or 'midpoint', got {method!r}")
        n_steps = int(np.ceil(horizon / dt - 1e-9))
        t = dt * np.arange(n_steps + 1)
        if len(x) == 1:
            out = self._integrate_one(x[0], n_steps, dt, method)
            return t, (out if single else out[None])
        out = np.empty((len(x), n_steps + 1, STATE_DIM))
        x = x.copy()
        x[:, Q] = quat_normalize(x[:, Q])
        out[:, 0] = x
        if method == "midpoint" or n_steps < 2:
            for i in range(n_steps):
                x = self._step(x, dt)
                x[:, Q] = quat_normalize(x[:, Q])
                out[:, i + 1] = x
        else:
            self._integrate_ab2(x, n_steps, dt, out)
        return t, (out[0] if single else out)

    # ------------------------------------------- one trajectory, in floats
    def _acc_floats(self, q, v, w):
        """Accelerations ``(p̈, ω̇)`` as 6 floats of one state given as tuples of
        floats: the quaternion q (4, normalised here), ṗ and ω (3 each)."""
        qw, qx, qy, qz = q
        if self.regressor == "ballistic":
            return (*self._gravity, 0.0, 0.0, 0.0)
        if self.regressor == "drag":
            k = self.drag_ * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            g0, g1, g2 = self._gravity
            return g0 - k * v[0], g1 - k * v[1], g2 - k * v[2], 0.0, 0.0, 0.0
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
        r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
        r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        v0, v1, v2 = v
        u = (r00 * v0 + r10 * v1 + r20 * v2, r01 * v0 + r11 * v1 + r21 * v2, r02 * v0 + r12 * v1 + r22 * v2, *w)
        # standardised and clipped to the training range, as in _acc_parts
        un = np.array([min(max((ui - m) / s, lo), hi) for ui, m, s, lo, hi in zip(u, *self._u_lists)])
        y0, y1, y2, y3, y4, y5 = (self.regressor_.predict_one(un) * self.y_scale_ + self.y_mean_).tolist()
        g0, g1, g2 = self._gravity
        return (g0 + r00 * y0 + r01 * y1 + r02 * y2, g1 + r10 * y0 + r11 * y1 + r12 * y2,
                g2 + r20 * y0 + r21 * y1 + r22 * y2, y3, y4, y5)

    def _integrate_one(self, x0, n_steps, dt, method):
        """:meth:`predict_trajectory` of one state (13,) with scalar arithmetic for the
        rigid-body parts (a 13-number state is cheaper in Python floats than in a
        dozen numpy calls per step); the same schemes as the batched path, to rounding."""
        p = x0[P].tolist()
        q = _qnormalize(x0[Q].tolist())
        v = x0[V].tolist()
        w = x0[W].tolist()
        rows = [(*p, *q, *v, *w)]
        acc = self._acc_floats
        prev = None
        for i in range(n_steps):
            a = acc(q, v, w)
            if method == "midpoint" or i == 0:
                h = 0.5 * dt
                qm = _qmul_exp(q, h * w[0], h * w[1], h * w[2])
                vm = (v[0] + h * a[0], v[1] + h * a[1], v[2] + h * a[2])
                wm = (w[0] + h * a[3], w[1] + h * a[4], w[2] + h * a[5])
                a2 = acc(qm, vm, wm)
                p_new = (p[0] + dt * vm[0], p[1] + dt * vm[1], p[2] + dt * vm[2])
                q_new = _qmul_exp(q, dt * wm[0], dt * wm[1], dt * wm[2])
                v_new = (v[0] + dt * a2[0], v[1] + dt * a2[1], v[2] + dt * a2[2])
                w_new = (w[0] + dt * a2[3], w[1] + dt * a2[4], w[2] + dt * a2[5])
            else:  # two-step Adams-Bashforth (started by the midpoint step)
                c1, c0 = 1.5 * dt, 0.5 * dt
                vp, wp, ap = prev
                p_new = tuple(p[j] + c1 * v[j] - c0 * vp[j] for j in range(3))
                q_new = _qmul_exp(q, *(c1 * w[j] - c0 * wp[j] for j in range(3)))
                v_new = tuple(v[j] + c1 * a[j] - c0 * ap[j] for j in range(3))
                w_new = tuple(w[j] + c1 * a[3 + j] - c0 * ap[3 + j] for j in range(3))
            prev = (v, w, a)
            p, q, v, w = p_new, _qnormalize(q_new), v_new, w_new
            rows.append((*p, *q, *v, *w))
        return np.array(rows)

    def _integrate_ab2(self, x, n_steps, dt, out):
        """Two-step Adams-Bashforth on R³ x SO(3), writing states into out[:, 1:]."""
        a_prev, wd_prev = self._acc_parts(x[:, Q], x[:, V], x[:, W])
        v_prev, w_prev = x[:, V].copy(), x[:, W].copy()
        x = self._step(x, dt)  # start-up step (midpoint)
        x[:, Q] = quat_normalize(x[:, Q])
        out[:, 1] = x
        p, q, v, w = x[:, P].copy(), x[:, Q].copy(), x[:, V].copy(), x[:, W].copy()
        c1, c0 = 1.5 * dt, 0.5 * dt
        for i in range(1, n_steps):
            a, wd = self._acc_parts(q, v, w, unit=True)  # products of unit quaternions
            p_new = p + c1 * v - c0 * v_prev
            q = quat_multiply(q, quat_exp(c1 * w - c0 * w_prev))
            v_prev, w_prev = v, w
            v = v + c1 * a - c0 * a_prev
            w = w + c1 * wd - c0 * wd_prev
            a_prev, wd_prev, p = a, wd, p_new
            row = out[:, i + 1]
            row[:, P], row[:, Q], row[:, V], row[:, W] = p, q, v, w
        # unit quaternions up to rounding (products of exact unit quaternions): renormalise once
        out[:, 1:, Q] /= np.linalg.norm(out[:, 1:, Q], axis=-1, keepdims=True)

    # -------------------------------------------------- filter interface
    def _euler_step(self, x, dt):
        """Symplectic Euler step on R³ x SO(3) (one model evaluation): the filter's
        transition at the sensor rate, where measurements correct the O(dt²) error."""
        a, wd = self._acceleration(x)
        out = np.empty_like(x)
        out[:, V] = x[:, V] + dt * a
        out[:, W] = x[:, W] + dt * wd
        out[:, P] = x[:, P] + dt * out[:, V]
        out[:, Q] = quat_multiply(x[:, Q], quat_exp(dt * out[:, W]))
        return out

    def transition(self, state, dt: float):
        """The state (13,) ``dt`` seconds later, for the EKF: one symplectic Euler
        step (quaternion not renormalised). Use :meth:`predict_trajectory` to predict."""
        return self._euler_step(np.asarray(state, dtype=float)[None], float(dt))[0]

    def transition_jacobian(self, state, dt: float, eps: float = 1e-6):
        """Jacobian (13, 13) of :meth:`transition` by central differences (one batch of
        26 states): the reference for the analytic :meth:`jacobian`."""
        x = np.asarray(state, dtype=float)
        E = eps * np.eye(STATE_DIM)
        y = self._euler_step(np.concatenate([x + E, x - E]), float(dt))
        return ((y[:STATE_DIM] - y[STATE_DIM:]) / (2 * eps)).T

    def linearize(self, state, dt: float):
        """:meth:`transition` and its Jacobian together, for the EKF.

        The Jacobian is analytic: the regressor's Jacobian with respect to its inputs
        (analytic for the ESN, central differences in the 6 inputs for the others)
        chained with the feature map (rotation of the velocity into the object frame,
        the quaternion normalisation, input clipping) and with the symplectic Euler
        step (quaternion exponential). :meth:`transition_jacobian` is the
        finite-difference reference.

        Parameters
        ----------
        state : array_like (13,)
        dt : float

        Returns
        -------
        x_next : ndarray (13,)
        F : ndarray (13, 13)
        """
        x = np.asarray(state, dtype=float)
        if x.shape != (STATE_DIM,):
            raise ValueError(f"state must have shape (13,), got {x.shape}")
        return self._linearize_one(x, float(dt))

    def jacobian(self, state, dt: float):
        """Analytic Jacobian (13, 13) of :meth:`transition` (see :meth:`linearize`)."""
        return self.linearize(state, dt)[1]

    def _linearize_one(self, x, dt):
        """Symplectic Euler step of one state (13,) and its analytic Jacobian (no checks):
        compiled kernels (:func:`_learned_linearization`, :func:`_euler_linearization`)
        around the regressor's input Jacobian."""
        if self.regressor in _PHYSICAL:
            acc = np.zeros(6)
            acc[:3] = GRAVITY
            A = np.zeros((6, 10))
            if self.regressor == "drag":
                v = x[V]
                speed = math.sqrt(v @ v)
                if speed > 0:
                    A[:3, 4:7] = -self.drag_ * (speed * np.eye(3) + v[:, None] * v / speed)
                acc[:3] -= self.drag_ * speed * v
            return _euler_linearization(x, dt, acc, A)
        c = self._lin_consts
        yn, Jn = self.regressor_.predict_jac_one(_model_input(x, c, _B))
        return _learned_linearization(x, dt, yn, Jn, c, _B)

    # Protocol of probmp.filtering.FactorGraphEKF
    f = transition

    # ------------------------------------------------------------------- io
    def to_state(self):
        self._check_fitted()
        params = {"regressor": self.regressor, "regressor_options": self.regressor_options,
                  "window": int(self.window), "polyorder": int(self.polyorder),
                  "max_samples": int(self.max_samples), "n_samples": int(self.n_samples_),
                  "fit_time": float(self.fit_time_)}
        arrays = {}
        if self.regressor == "drag":
            params["drag"] = self.drag_
        elif self.regressor in REGRESSORS:
            if not self.regressor_.saveable:
                raise TypeError(f"FlightDynamics(regressor={self.regressor!r}) wraps a scikit-learn model, "
                                "which cannot be saved without pickle; probmp model files never use pickle")
            params["adapter"], arrays = self.regressor_.state()
            arrays = {f"reg/{k}": v for k, v in arrays.items()}
            for k in ("u_mean", "u_scale", "y_mean", "y_scale", "u_low", "u_high"):
                arrays[k] = getattr(self, k + "_")
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(params["regressor"], params["regressor_options"], params["window"],
                    params["polyorder"], params["max_samples"])
        model._check_params()
        model.n_samples_ = int(params["n_samples"])
        model.fit_time_ = float(params["fit_time"])
        if model.regressor == "drag":
            model.drag_ = float(params["drag"])
        elif model.regressor in REGRESSORS:
            own = {k[4:]: v for k, v in arrays.items() if k.startswith("reg/")}
            model.regressor_ = REGRESSORS[model.regressor].from_state(params["adapter"], own)
            for k in ("u_mean", "u_scale", "y_mean", "y_scale", "u_low", "u_high"):
                setattr(model, k + "_", check_array(arrays[k], k, shape=(6,)))
        model._prepare()
        model.fitted_ = True
        return model


# -------------------------------------------------------------------- errors
def flight_errors(predicted, truth):
    """Grasp-point position error (m) and orientation error (rad) per sample.

    Parameters
    ----------
    predicted, truth : array_like (..., 13)

    Returns
    -------
    position_error, orientation_error : ndarray (...)
    """
    predicted = np.asarray(predicted, dtype=float)
    truth = np.asarray(truth, dtype=float)
    if predicted.shape != truth.shape or predicted.shape[-1] != STATE_DIM:
        raise ValueError(f"predicted and truth must have the same shape (..., 13), got {predicted.shape} and {truth.shape}")
    return (np.linalg.norm(predicted[..., P] - truth[..., P], axis=-1),
            quat_angle(quat_normalize(predicted[..., Q]), quat_normalize(truth[..., Q])))


# ------------------------------------------------------------------- tracker
@numba.njit(cache=True)
def _pose_residual(z, z_pred):
    """Measurement residual (7,) of a frame z (7,) = (position, quaternion): the
    quaternion part with the measured quaternion's sign closest to the prediction."""
    y = z - z_pred
    if z[3] * z_pred[3] + z[4] * z_pred[4] + z[5] * z_pred[5] + z[6] * z_pred[6] < 0:
        for i in range(3, 7):
            y[i] = -z[i] - z_pred[i]
    return y


@numba.njit(cache=True)
def _normalize_quaternion(x):
    """Copy of a state (13,) with its quaternion normalised."""
    x = x.copy()
    n = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] /= n
    return x


class FlightTracker:
    """Track a thrown object's state from mocap frames with the factor-graph EKF.

    The EKF (:class:`probmp.filtering.FactorGraphEKF`) uses the flight model's
    transition and its Jacobian; the measurement is the grasp point's position and
    quaternion (7 numbers, linear in the state); the quaternion residual takes the
    measured quaternion's sign closest to the prediction, and the state's quaternion
    is renormalised after every step. The filter starts from the first two valid
    frames (finite-difference velocity and angular velocity); after
    ``max_rejections`` consecutive gated frames it restarts from the latest two.

    Parameters
    ----------
    model : FlightDynamics
        Fitted model.
    noise_position : float
        Measurement noise, m.
    noise_rotation : float
        Orientation measurement noise, rad.
    acceleration_noise : float
        Process-noise density of the grasp-point acceleration, m/s² per √Hz.
    angular_acceleration_noise : float
        Process-noise density of ω̇, rad/s² per √Hz.
    gate_probability : float or None
    max_rejections : int
    backend : {"gtsam", "numpy"}
    """

    def __init__(self, model, noise_position=1e-3, noise_rotation=np.deg2rad(0.5), acceleration_noise=0.5,
                 angular_acceleration_noise=5.0, gate_probability=0.9999, max_rejections=6, backend="gtsam"):
        if not isinstance(model, FlightDynamics):
            raise TypeError(f"model must be a FlightDynamics, got {type(model).__name__}")
        model._check_fitted()
        self.model = model
        sp = check_positive(noise_position, "noise_position")
        sr = check_positive(noise_rotation, "noise_rotation")
        sa = check_positive(acceleration_noise, "acceleration_noise")
        sw = check_positive(angular_acceleration_noise, "angular_acceleration_noise")
        Qc = np.diag(np.concatenate([np.full(3, 1e-6), np.full(4, 1e-6), np.full(3, sa ** 2), np.full(3, sw ** 2)]))
        Rz = np.diag(np.concatenate([np.full(3, sp ** 2), np.full(4, (0.5 * sr) ** 2)]))
        self._P0 = np.diag(np.concatenate([np.full(3, 4 * sp ** 2), np.full(4, sr ** 2), np.full(3, 0.3 ** 2), np.full(3, 3.0 ** 2)]))
        self.max_rejections = int(max_rejections)
        self.ekf = FactorGraphEKF(model, Qc, Rz, measurement_matrix=np.eye(7, STATE_DIM),
                                  gate_probability=gate_probability, residual=_pose_residual,
                                  normalize=_normalize_quaternion, backend=backend)
        self._pending = None
        self._streak = 0
        self.initialized = False
        self.n_restarts_ = 0

    def update(self, z, t: float) -> bool:
        """Fuse one frame ``z`` (7,) = (position, quaternion) at time ``t`` (NaN = dropped).

        Returns True if the frame was fused.
        """
        z = np.asarray(z, dtype=float)
        if z.shape != (7,):
            raise ValueError(f"z must have shape (7,) (position, quaternion), got {z.shape}")
        valid = math.isfinite(z.sum())
        if not self.initialized:
            if not valid:
                return False
            if self._pending is None or t <= self._pending[1]:
                self._pending = (z.copy(), float(t))
                return False
            z0, t0 = self._pending
            dt = float(t) - t0
            q0 = z0[3:] / np.linalg.norm(z0[3:])
            q1 = z[3:] / np.linalg.norm(z[3:])
            if q0 @ q1 < 0:
                q1 = -q1
            rel = quat_multiply(q0 * np.array([1.0, -1, -1, -1]), q1)
            x0 = np.concatenate([z[:3], q1, (z[:3] - z0[:3]) / dt, quat_log(rel) / dt])
            self.ekf.initialize(x0, self._P0, float(t))
            self.initialized = True
            self._pending = None
            self._streak = 0
            return True
        try:
            accepted = self.ekf.update(z if valid else None, t)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # diverged (gtsam: indeterminate system)
            logger.info("FlightTracker: filter failed (%s), restarting", exc)
            self.initialized = False
            self._pending = (z.copy(), float(t)) if valid else None
            self.n_restarts_ += 1
            return False
        if valid and not accepted:
            self._streak += 1
            if self._streak >= self.max_rejections:
                logger.info("FlightTracker: %d consecutive gated frames, restarting", self._streak)
                self.initialized = False
                self._pending = (z.copy(), float(t))
                self.n_restarts_ += 1
        else:
            self._streak = 0
        return accepted

    @property
    def state_(self) -> np.ndarray:
        """Current state estimate (13,)."""
        if not self.initialized:
            raise ValueError("the tracker has not seen two valid frames yet")
        return self.ekf.x_.copy()

    def predict(self, horizon: float, dt: float = 0.025):
        """Predicted trajectory ``(t, states (n_steps + 1, 13))`` from the current estimate."""
        t, xs = self.model.predict_trajectory(self.state_, horizon, dt)
        return t + self.ekf.t_, xs

    def track(self, t, z):
        """Run over frames; return the estimates (T, 13) (NaN before initialisation).

        Parameters
        ----------
        t : array_like (T,)
        z : array_like (T, 7)
        """
        t = check_array(t, "t", ndim=1)
        z = check_array(z, "z", shape=(len(t), 7), finite=False)
        out = np.full((len(t), STATE_DIM), np.nan)
        for k in range(len(t)):
            self.update(z[k], t[k])
            if self.initialized:
                out[k] = self.ekf.x_
        return out


# ----------------------------------------------------------------- evaluation
def evaluate_predictions(models, tracker_model, throws, measurements, horizons=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
                         dt: float = 0.025, first_frame: int = 12, frame_stride: int = 4, tracker_options=None):
    """Prediction errors of several models from EKF-filtered states.

    Every test throw is tracked once by a :class:`FlightTracker` running
    ``tracker_model``; from the filtered state at frames ``first_frame``,
    ``first_frame + frame_stride``, ... every model predicts ``max(horizons)`` ahead
    and is compared with the ground truth.

    Parameters
    ----------
    models : dict of str -> FlightDynamics
    tracker_model : FlightDynamics
    throws : list of ds.throws.Throw
        Ground truth (sampled at the sensor rate).
    measurements : list of ds.throws.Measurements
    horizons : sequence of float
        s; multiples of ``dt``.
    dt : float
        Integration step; a multiple of the frame period.
    first_frame, frame_stride : int
    tracker_options : dict, optional
        Keyword arguments of :class:`FlightTracker`.

    Returns
    -------
    dict with
        ``position`` : {model: ndarray (n_predictions, n_horizons)} errors, m;
        ``orientation`` : {model: ndarray (n_predictions, n_horizons)} errors, rad;
        ``tracker_step_s`` : ndarray of the tracker's per-frame CPU times, s;
        ``predictions`` : {model: ndarray (n_predictions, n_steps + 1, 13)};
        ``starts`` : list of (throw index, frame index).
    """
    if len(throws) != len(measurements) or len(throws) == 0:
        raise ValueError("throws and measurements must be non-empty lists of the same length")
    horizon = max(horizons)
    frame_dt = float(measurements[0].t[1] - measurements[0].t[0])
    stride = int(round(dt / frame_dt))
    if stride < 1 or abs(stride * frame_dt - dt) > 1e-9:
        raise ValueError(f"dt ({dt}) must be a multiple of the frame period ({frame_dt})")
    cols = [int(round(h / dt)) for h in horizons]
    if any(abs(c * dt - h) > 1e-9 for c, h in zip(cols, horizons)):
        raise ValueError("horizons must be multiples of dt")
    n_ahead = int(round(horizon / frame_dt))
    starts, states, truths, step_s = [], [], [], []
    for j, (th, meas) in enumerate(zip(throws, measurements)):
        tracker = FlightTracker(tracker_model, **(tracker_options or {}))
        est = np.full((len(meas.t), STATE_DIM), np.nan)
        frames, times = meas.z, meas.t  # (Measurements.z is assembled on access: once, outside the timing)
        for k in range(len(times)):
            t0 = time.process_time()
            tracker.update(frames[k], times[k])
            step_s.append(time.process_time() - t0)
            if tracker.initialized:
                est[k] = tracker.ekf.x_
        for i in range(first_frame, len(meas.t) - n_ahead, frame_stride):
            if np.all(np.isfinite(est[i])):
                starts.append((j, i))
                states.append(est[i])
                truths.append(th.state[i:i + n_ahead + 1:stride])
    if not states:
        raise ValueError("no start frame leaves the full horizon inside the throws")
    states = np.array(states)
    truths = np.array(truths)
    out = {"position": {}, "orientation": {}, "predictions": {}, "starts": starts, "tracker_step_s": np.array(step_s)}
    for name, model in models.items():
        _, pred = model.predict_trajectory(states, horizon, dt)
        pe, oe = flight_errors(pred[:, cols], truths[:, cols])
        out["position"][name], out["orientation"][name], out["predictions"][name] = pe, oe, pred
    return out
