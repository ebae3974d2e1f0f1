"""Linearisation of the EKF transition of the flight models: readable numpy references.

The EKF (:class:`ds.flight.tracker.FlightTracker`) propagates the state with one symplectic
Euler step (:func:`ds.flight.integration.symplectic_euler_step`) and needs its Jacobian
(13, 13). It is analytic: the regressor's input Jacobian (analytic for the ESN and the
physical laws, central differences in the 6 inputs otherwise) chained with the feature map
(rotation of the velocity into the object frame, the quaternion normalisation, input
clipping) and with the step (quaternion exponential).

The default path is the compiled kernels of ``ds/flight/_kernels.py``; this module holds
the same algorithms in plain numpy, written to be read, and tests check that kernels and
references agree on random inputs. The constants ``c`` (39,) are
:meth:`ds.flight.features.FeatureScaling.packed`, ``B`` is
:data:`ds.flight.features.ROTATION_COEFFICIENTS`.

Notation: ``q̂ = q / |q|``, ``R = R(q̂) = Σ_kj q̂_k q̂_j B_kj``, ``u = (Rᵀ ṗ, ω)``, the
regressor's input ``u_c = clip((u - u_mean) / u_scale, u_low, u_high)``, its output
``y = y_n y_scale + y_mean``, and the accelerations ``(p̈, ω̇) = (g + R y_p, y_ω)``.
"""

from __future__ import annotations

import numpy as np

from probmp.rotations import hamilton_coefficients, quat_exp
from probmp.validation import check_array, check_positive

__all__ = ["model_input", "model_linearization", "euler_linearization", "pose_residual", "normalize_quaternion"]

_T = hamilton_coefficients()  # (a ⊗ b)_k = Σ_ij a_i b_j T_ijk


def _state(x, name="x"):
    """A finite state (13,) with a non-zero quaternion (the references check their inputs;
    the compiled kernels of the EKF's per-step path are called after the model's checks)."""
    x = check_array(x, name, shape=(13,))
    if not np.max(np.abs(x[3:7])) > 0:
        raise ValueError(f"{name} holds a zero quaternion")
    return x


def _constants(c, B):
    return check_array(c, "c", shape=(39,), finite=False), check_array(B, "B", shape=(4, 4, 3, 3))


def _unpack(c):
    return c[0:6], c[6:12], c[12:18], c[18:24], c[24:30], c[30:36], c[36:39]


def model_input(x, c, B):
    """The regressor's input ``u_c`` (6,) of a state x (13,)."""
    x = _state(x)
    c, B = _constants(c, B)
    u_mean, u_scale, u_low, u_high = _unpack(c)[:4]
    qh = x[3:7] / np.linalg.norm(x[3:7])
    R = np.einsum("k,j,kjab->ab", qh, qh, B)
    u = np.concatenate([R.T @ x[7:10], x[10:13]])
    return np.clip((u - u_mean) / u_scale, u_low, u_high)


def model_linearization(x, dt, yn, Jn, c, B):
    """Symplectic Euler step of a state x (13,) and its Jacobian (13, 13), given the
    regressor's standardised output ``yn`` (6,) and Jacobian ``Jn`` (6, 6) at
    :func:`model_input` of the state (reference of the compiled kernel)."""
    x = _state(x)
    dt = check_positive(dt, "dt")
    yn = check_array(yn, "yn", shape=(6,))
    Jn = check_array(Jn, "Jn", shape=(6, 6))
    c, B = _constants(c, B)
    u_mean, u_scale, u_low, u_high, y_mean, y_scale, g = _unpack(c)
    nq = np.linalg.norm(x[3:7])
    qh = x[3:7] / nq
    v = x[7:10]
    R = np.einsum("k,j,kjab->ab", qh, qh, B)
    dR = 2.0 * np.einsum("j,kjab->kab", qh, B)                       # ∂R/∂q̂_k
    un = (np.concatenate([R.T @ v, x[10:13]]) - u_mean) / u_scale
    inside = np.clip(un, u_low, u_high) == un                        # clipped inputs: zero slope
    y = yn * y_scale + y_mean
    K = Jn * y_scale[:, None] / u_scale[None, :] * inside[None, :]   # dy/du (original units)
    G = np.zeros((6, 10))                                            # ∂u/∂(q̂, ṗ, ω)
    G[:3, :4] = np.einsum("kab,a->bk", dR, v)                        # ∂(Rᵀ v)/∂q̂
    G[:3, 4:7] = R.T
    G[3:, 7:] = np.eye(3)
    KG = K @ G
    acc = np.concatenate([g + R @ y[:3], y[3:]])
    A = np.zeros((6, 10))                                            # ∂(p̈, ω̇)/∂(q̂, ṗ, ω)
    A[:3] = R @ KG[:3]
    A[:3, :4] += np.einsum("kab,b->ak", dR, y[:3])                   # ∂(R y_p)/∂q̂ at fixed y
    A[3:] = KG[3:]
    A[:, :4] = A[:, :4] @ (np.eye(4) - np.outer(qh, qh)) / nq        # ∂q̂/∂q
    return euler_linearization(x, dt, acc, A)


def euler_linearization(x, dt, acc, A):
    """Symplectic Euler step of a state x (13,) with accelerations ``acc = (p̈, ω̇)`` (6,)
    and their Jacobian ``A`` (6, 10) with respect to (q, ṗ, ω): the next state (13,)
    (quaternion not renormalised) and the step's Jacobian (13, 13) (reference of the
    compiled kernel).

    ``v' = v + dt p̈``, ``ω' = ω + dt ω̇``, ``p' = p + dt v'``, ``q' = q ⊗ e``, ``e = exp(φ)``,
    ``φ = dt ω'``.
    """
    x = _state(x)
    dt = check_positive(dt, "dt")
    acc = check_array(acc, "acc", shape=(6,))
    A = check_array(A, "A", shape=(6, 10))
    F = np.zeros((13, 13))
    x_next = np.empty(13)
    x_next[7:13] = x[7:13] + dt * acc
    x_next[:3] = x[:3] + dt * x_next[7:10]
    F[7:13, 7:13] = np.eye(6)
    F[7:13, 3:13] += dt * A                                          # ∂(v', ω')/∂(q, ṗ, ω)
    F[:3, :3] = np.eye(3)
    F[:3, 3:13] = dt * F[7:10, 3:13]                                 # ∂p'/∂(q, ṗ, ω)
    phi = dt * x_next[10:13]
    theta = np.linalg.norm(phi)
    e = quat_exp(phi)
    s = np.sin(theta / 2) / theta if theta > 1e-8 else 0.5           # e = (cos(θ/2), s φ)
    # (ds/dθ) / θ, by its series where the closed form cancels
    c2 = (0.5 * np.cos(theta / 2) - s) / theta ** 2 if theta > 1e-3 else -1.0 / 24.0 + theta ** 2 / 960.0
    de = np.vstack([-0.5 * s * phi, s * np.eye(3) + c2 * np.outer(phi, phi)])  # ∂e/∂φ (4, 3)
    Lq = np.einsum("i,ijk->kj", x[3:7], _T)                          # q ⊗ e = L(q) e
    Me = np.einsum("j,ijk->ki", e, _T)                               # q ⊗ e = M(e) q
    x_next[3:7] = Lq @ e
    F[3:7, 3:13] = Lq @ (dt * de) @ F[10:13, 3:13]                   # through ω'
    F[3:7, 3:7] += Me                                                # through q
    return x_next, F


def pose_residual(z, z_pred):
    """Measurement residual (7,) of a frame z (7,) = (position, quaternion): the
    quaternion part with the measured quaternion's sign closest to the prediction."""
    z = check_array(z, "z", shape=(7,))
    z_pred = check_array(z_pred, "z_pred", shape=(7,))
    y = z - z_pred
    if z[3:7] @ z_pred[3:7] < 0:
        y[3:7] = -z[3:7] - z_pred[3:7]
    return y


def normalize_quaternion(x):
    """Copy of a state (13,) with its quaternion normalised."""
    x = _state(x).copy()
    x[3:7] /= np.linalg.norm(x[3:7])
    return x
