"""Integration rules of the flight models on R³ x SO(3).

A flight state is ``x = (p, q, ṗ, ω)`` (13,) (:mod:`ds.flight.features`); a model gives the
accelerations ``(p̈, ω̇)``. Positions and velocities are integrated as vectors, the
orientation by the exponential map, ``q ← q ⊗ exp(ω̃ dt)`` (ω in the object frame).

Every rule has one readable reference, batched over start states with numpy, and a fast
path registered beside it in :data:`INTEGRATORS` (the way ``movement_primitives`` registers
its DMP step functions): a single start state integrated with scalar Python floats for the
rigid-body parts, which for a 13-number state is cheaper than a dozen numpy calls per step
(about 4x faster for one trajectory, the catching use). The fast path computes the same
scheme; tests check that both agree to rounding.

Rules:

* ``"midpoint"``: the explicit midpoint rule (two model evaluations per step);
* ``"ab2"``: the two-step Adams-Bashforth rule (one evaluation per step, started by a
  midpoint step; about half the cost).

For a hammer spinning at up to 14 rad/s, at dt = 0.025 s the integration error at 0.5 s is
~7 mm (midpoint) and ~2 cm (ab2) in median, against a 1/480 s reference.
:func:`symplectic_euler_step` is the EKF's transition at the sensor rate (one evaluation;
the measurements correct its O(dt²) error).

Interfaces: the batched rules take ``acceleration(q (n, 4), v (n, 3), w (n, 3), unit) ->
(p̈ (n, 3), ω̇ (n, 3))`` (``unit``: the quaternions are already normalised); the fast paths
take ``acceleration(q, v, w) -> 6 floats`` of tuples of floats (q normalised by the callee).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from ds.flight.features import P, Q, STATE_DIM, V, W
from probmp.rotations import quat_exp, quat_multiply, quat_multiply_exp_scalar, quat_normalize, quat_normalize_scalar
from probmp.validation import MAX_ELEMENTS, check_array, check_int, check_positive

__all__ = ["symplectic_euler_step", "midpoint_step", "integrate_midpoint", "integrate_ab2",
           "integrate_midpoint_scalar", "integrate_ab2_scalar", "Integrator", "INTEGRATORS"]


# ------------------------------------------------------- argument checks
def _check_args(acceleration, x, name, dt, n_steps=None, batched=True):
    """The checks of every public rule, once at its entry (the per-step calls inside the
    rules are unchecked): ``acceleration`` callable, states finite (n, 13) (or (13,) for
    the scalar paths) with no zero quaternion, ``dt`` > 0, ``n_steps`` an int >= 0 whose
    path fits :data:`probmp.validation.MAX_ELEMENTS`."""
    if not callable(acceleration):
        raise TypeError(f"acceleration must be callable, got {type(acceleration).__name__}")
    x = check_array(x, name, ndim=2 if batched else 1)
    if x.shape[-1] != STATE_DIM:
        raise ValueError(f"{name} must have shape {'(n, 13)' if batched else '(13,)'}: (p, q, ṗ, ω), got {x.shape}")
    if not np.all(np.max(np.abs(x[..., Q]), axis=-1) > 0):
        raise ValueError(f"{name} holds a zero quaternion")
    dt = check_positive(dt, "dt")
    if n_steps is not None:
        n_rows = len(x) if batched else 1
        n_steps = check_int(n_steps, "n_steps", minimum=0, maximum=MAX_ELEMENTS // (STATE_DIM * n_rows) - 1)
    return x, dt, n_steps


# ------------------------------------------------------- batched references
def symplectic_euler_step(acceleration, x, dt, *, check: bool = True):
    """One symplectic Euler step of states (n, 13) (quaternion not renormalised):
    ``v' = v + dt p̈``, ``ω' = ω + dt ω̇``, ``p' = p + dt v'``, ``q' = q ⊗ exp(dt ω')``.

    ``check=False`` skips the argument checks (the seam for the EKF's per-step transition,
    :meth:`ds.flight.model.FlightDynamics.transition`, which checked its state and dt)."""
    if check:
        x, dt, _ = _check_args(acceleration, x, "x", dt)
    a, wd = acceleration(x[:, Q], x[:, V], x[:, W], False)
    out = np.empty_like(x)
    out[:, V] = x[:, V] + dt * a
    out[:, W] = x[:, W] + dt * wd
    out[:, P] = x[:, P] + dt * out[:, V]
    out[:, Q] = quat_multiply(x[:, Q], quat_exp(dt * out[:, W], check=False), check=False)
    return out


def midpoint_step(acceleration, x, dt):
    """One explicit-midpoint step of states (n, 13) (quaternion not renormalised)."""
    x, dt, _ = _check_args(acceleration, x, "x", dt)
    return _midpoint_step(acceleration, x, dt)


def _midpoint_step(acceleration, x, dt):
    a, wd = acceleration(x[:, Q], x[:, V], x[:, W], False)
    h = 0.5 * dt
    mid = np.empty_like(x)
    mid[:, P] = x[:, P] + h * x[:, V]
    mid[:, Q] = quat_multiply(x[:, Q], quat_exp(h * x[:, W], check=False), check=False)
    mid[:, V] = x[:, V] + h * a
    mid[:, W] = x[:, W] + h * wd
    a2, wd2 = acceleration(mid[:, Q], mid[:, V], mid[:, W], False)
    out = np.empty_like(x)
    out[:, P] = x[:, P] + dt * mid[:, V]
    out[:, Q] = quat_multiply(x[:, Q], quat_exp(dt * mid[:, W], check=False), check=False)
    out[:, V] = x[:, V] + dt * a2
    out[:, W] = x[:, W] + dt * wd2
    return out


def integrate_midpoint(acceleration, x0, dt, n_steps):
    """Explicit midpoint rule from start states x0 (n, 13): states (n, n_steps + 1, 13),
    quaternions renormalised after every step."""
    x0, dt, n_steps = _check_args(acceleration, x0, "x0", dt, n_steps)
    return _integrate_midpoint(acceleration, x0, dt, n_steps)


def _integrate_midpoint(acceleration, x0, dt, n_steps):
    out = np.empty((len(x0), n_steps + 1, STATE_DIM))
    x = x0.copy()
    x[:, Q] = quat_normalize(x[:, Q])
    out[:, 0] = x
    for i in range(n_steps):
        x = _midpoint_step(acceleration, x, dt)
        x[:, Q] = quat_normalize(x[:, Q], check=False)
        out[:, i + 1] = x
    return out


def integrate_ab2(acceleration, x0, dt, n_steps):
    """Two-step Adams-Bashforth rule from start states x0 (n, 13), started by a midpoint
    step: states (n, n_steps + 1, 13)."""
    x0, dt, n_steps = _check_args(acceleration, x0, "x0", dt, n_steps)
    if n_steps < 2:
        return _integrate_midpoint(acceleration, x0, dt, n_steps)
    out = np.empty((len(x0), n_steps + 1, STATE_DIM))
    x = x0.copy()
    x[:, Q] = quat_normalize(x[:, Q])
    out[:, 0] = x
    a_prev, wd_prev = acceleration(x[:, Q], x[:, V], x[:, W], False)
    v_prev, w_prev = x[:, V].copy(), x[:, W].copy()
    x = _midpoint_step(acceleration, x, dt)  # start-up step
    x[:, Q] = quat_normalize(x[:, Q])
    out[:, 1] = x
    p, q, v, w = x[:, P].copy(), x[:, Q].copy(), x[:, V].copy(), x[:, W].copy()
    c1, c0 = 1.5 * dt, 0.5 * dt
    for i in range(1, n_steps):
        a, wd = acceleration(q, v, w, True)  # products of unit quaternions
        p_new = p + c1 * v - c0 * v_prev
        q = quat_multiply(q, quat_exp(c1 * w - c0 * w_prev, check=False), check=False)
        v_prev, w_prev = v, w
        v = v + c1 * a - c0 * a_prev
        w = w + c1 * wd - c0 * wd_prev
        a_prev, wd_prev, p = a, wd, p_new
        row = out[:, i + 1]
        row[:, P], row[:, Q], row[:, V], row[:, W] = p, q, v, w
    # unit quaternions up to rounding (products of exact unit quaternions): renormalise once
    out[:, 1:, Q] /= np.linalg.norm(out[:, 1:, Q], axis=-1, keepdims=True)
    return out


# ---------------------------------------------- fast paths: one state, floats
def _midpoint_scalar(acceleration, p, q, v, w, a, dt):
    """One midpoint step in floats, given the acceleration ``a`` (6 floats) at the start."""
    h = 0.5 * dt
    qm = quat_multiply_exp_scalar(q, h * w[0], h * w[1], h * w[2])
    vm = (v[0] + h * a[0], v[1] + h * a[1], v[2] + h * a[2])
    wm = (w[0] + h * a[3], w[1] + h * a[4], w[2] + h * a[5])
    a2 = acceleration(qm, vm, wm)
    return ((p[0] + dt * vm[0], p[1] + dt * vm[1], p[2] + dt * vm[2]),
            quat_multiply_exp_scalar(q, dt * wm[0], dt * wm[1], dt * wm[2]),
            (v[0] + dt * a2[0], v[1] + dt * a2[1], v[2] + dt * a2[2]),
            (w[0] + dt * a2[3], w[1] + dt * a2[4], w[2] + dt * a2[5]))


def _start(x0):
    return x0[P].tolist(), quat_normalize_scalar(x0[Q].tolist()), x0[V].tolist(), x0[W].tolist()


def integrate_midpoint_scalar(acceleration, x0, dt, n_steps):
    """:func:`integrate_midpoint` of one start state x0 (13,) in floats: (n_steps + 1, 13)."""
    x0, dt, n_steps = _check_args(acceleration, x0, "x0", dt, n_steps, batched=False)
    p, q, v, w = _start(x0)
    rows = [(*p, *q, *v, *w)]
    for _ in range(n_steps):
        p, q, v, w = _midpoint_scalar(acceleration, p, q, v, w, acceleration(q, v, w), dt)
        q = quat_normalize_scalar(q)
        rows.append((*p, *q, *v, *w))
    return np.array(rows)


def integrate_ab2_scalar(acceleration, x0, dt, n_steps):
    """:func:`integrate_ab2` of one start state x0 (13,) in floats: (n_steps + 1, 13)."""
    x0, dt, n_steps = _check_args(acceleration, x0, "x0", dt, n_steps, batched=False)
    p, q, v, w = _start(x0)
    rows = [(*p, *q, *v, *w)]
    c1, c0 = 1.5 * dt, 0.5 * dt
    prev = None
    for i in range(n_steps):
        a = acceleration(q, v, w)
        if i == 0:
            p_new, q_new, v_new, w_new = _midpoint_scalar(acceleration, p, q, v, w, a, dt)
        else:
            vp, wp, ap = prev
            p_new = tuple(p[j] + c1 * v[j] - c0 * vp[j] for j in range(3))
            q_new = quat_multiply_exp_scalar(q, *(c1 * w[j] - c0 * wp[j] for j in range(3)))
            v_new = tuple(v[j] + c1 * a[j] - c0 * ap[j] for j in range(3))
            w_new = tuple(w[j] + c1 * a[3 + j] - c0 * ap[3 + j] for j in range(3))
        prev = (v, w, a)
        p, q, v, w = p_new, quat_normalize_scalar(q_new), v_new, w_new
        rows.append((*p, *q, *v, *w))
    return np.array(rows)


class _IntegratorFields(NamedTuple):
    reference: Callable
    scalar: Callable


class Integrator(_IntegratorFields):
    """A rule's reference (batched numpy) and its fast single-state path (both callable,
    checked on construction)."""

    __slots__ = ()

    def __new__(cls, reference, scalar):
        for name, fn in (("reference", reference), ("scalar", scalar)):
            if not callable(fn):
                raise TypeError(f"{name} must be callable (acceleration, x0, dt, n_steps) -> states, got {type(fn).__name__}")
        return super().__new__(cls, reference, scalar)


#: Integration rules by name: the batched reference and the single-state fast path.
INTEGRATORS: dict[str, Integrator] = {
    "midpoint": Integrator(integrate_midpoint, integrate_midpoint_scalar),
    "ab2": Integrator(integrate_ab2, integrate_ab2_scalar),
}
