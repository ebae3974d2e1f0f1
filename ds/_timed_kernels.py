"""Compiled (numba) kernels of the timed reach's per-step path (:mod:`ds.timed`).

Private: :mod:`ds.timed` is the public module. Its readable references are the numpy code
there — :func:`ds.timed.single_point_field`'s mixture formula (the formula of
:meth:`ds.seds.SEDS.predict`) and :meth:`ds.timed.TimedReach.step` on a base DS without the
mixture attributes (:meth:`~ds.timed.TimedReach.desired` with ``_timed_one``) — and
tests/test_timed_ds.py checks that kernels and references agree on random inputs. The control
loop calls them at 1 kHz, where a dozen small numpy calls cost more than the arithmetic.
"""

import math

import numba
import numpy as np

__all__ = ["mixture_field_one", "timed_step"]


@numba.njit(cache=True)
def mixture_field_one(x, mu, Linv, log_c, A, target):
    """f(x) = Σ_k h_k(x) A_k (x − x*) (d,) of one point x (d,): a mixture of K linear systems, means
    ``mu`` (K, d), inverse Cholesky factors ``Linv`` (K, d, d) of the covariances, log weights with
    the normalisers ``log_c`` (K,), ``A`` (K, d, d), attractor ``target`` (d,); the responsibilities
    h by the log-sum-exp of the Gaussian log densities."""
    K, d = mu.shape
    a = np.empty(K)
    for k in range(K):
        s = 0.0
        for i in range(d):
            w = 0.0
            for j in range(d):
                w += Linv[k, i, j] * (x[j] - mu[k, j])
            s += w * w
        a[k] = log_c[k] - 0.5 * s
    top = a.max()
    total = 0.0
    for k in range(K):
        a[k] = math.exp(a[k] - top)
        total += a[k]
    e = x - target
    out = np.zeros(d)
    for k in range(K):
        h = a[k] / total
        for i in range(d):
            r = 0.0
            for j in range(d):
                r += A[k, i, j] * e[j]
            out[i] += h * r
    return out


@numba.njit(cache=True)
def timed_step(x, t, dt, command, target, target_velocity, set_time, arrival_time, origin,
               mu, Linv, log_c, A, base_target, exponent, min_cos, tau_min, max_speed, max_acceleration,
               timed, gain):
    """The next command (d,) of :meth:`ds.timed.TimedReach.step` at position x (d,) and time t, from the
    last ``command`` (d,), the target (x*(t) = target + target_velocity (t − set_time), arrival
    ``arrival_time``), the base DS's mixture (:func:`mixture_field_one`, evaluated at ``origin + e``)
    and the reach's settings."""
    d = x.shape[0]
    e = np.empty(d)
    for i in range(d):
        e[i] = x[i] - (target[i] + target_velocity[i] * (t - set_time))
    f = mixture_field_one(origin + e, mu, Linv, log_c, A, base_target)
    if timed:
        dist = math.sqrt(np.dot(e, e))
        if dist == 0.0:
            v = np.zeros(d)
        else:
            u = -e / dist
            nf = math.sqrt(np.dot(f, f))
            fhat = f / nf if nf > 0 else u
            cos = np.dot(fhat, u)
            dd = fhat + max(0.0, min_cos - cos) * u
            v = (exponent * dist / max(arrival_time - t, tau_min) / max(cos, min_cos)) * dd
    else:
        v = gain * f
    s = math.sqrt(np.dot(v, v))
    if s > max_speed:
        v = v * (max_speed / s)
    dv = (target_velocity + v) - command
    n = math.sqrt(np.dot(dv, dv))
    lim = max_acceleration * dt
    if n > lim:
        dv *= lim / n
    return command + dv
