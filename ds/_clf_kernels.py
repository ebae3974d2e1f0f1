"""Compiled (numba) kernel of the CLFDS field F(ξ) = f(ξ) + u(ξ, f(ξ)) (:mod:`ds.clf`).

Private: :mod:`ds.clf` is the public module. The readable reference is its numpy path,
:meth:`ds.clf.CLFDS.field_reference` — GMR (:meth:`probmp.gmm.GaussianMixture.regress`), the
WSAQF's value and gradient on each row's direction, the shaped rate
(:meth:`ds.lyapunov.ShapedRate.rate`) and :func:`ds.stabilizer.decay_command` — and
tests/test_clf.py checks that the two agree on random points near and far from the data. The
rollouts of the convergence check call the field about a hundred times per output step on
small row sets, where the dozens of numpy calls of the reference cost more than the arithmetic.
"""

import math

import numba
import numpy as np

__all__ = ["stabilized_field"]


@numba.njit(cache=True)
def stabilized_field(X, target, s_x, s_v, mu_in, maps, log_norms, mu_out, P0, P, c,
                     rho0, v_data, v_floor, beta, gamma, kappa_xi, sigma_xi, tau, out):
    """F(ξ) per row of X (n, d) into ``out`` (n, d); returns ok (n,) bool.

    GMR terms of the scaled mixture (``probmp.gmm.ConditionalTerms``: ``mu_in`` (K, d),
    ``maps`` (K, d, 2d), ``log_norms`` (K,), ``mu_out`` (K, d)) with the scales ``s_x``, ``s_v``;
    the WSAQF ``P0`` (d, d), ``P`` (L, d, d), ``c`` (L, d); the rate ρ(V) = ρ₀ (V/V_d)^{−β} below
    V_d and ρ₀ (V/V_d)^γ above, V/V_d floored at ``v_floor``; the command's κ_ξ, σ_ξ, τ. A row
    is not ok (its ``out`` undefined) where every GMR component's distance overflows (a far
    query, which the reference answers by the nearest component) or F is not finite.
    """
    n, d = X.shape
    K = mu_in.shape[0]
    L = P.shape[0]
    ok = np.ones(n, dtype=np.bool_)
    logp = np.empty(K)
    means = np.empty((K, d))
    xs = np.empty(d)
    f = np.empty(d)
    xt = np.empty(d)
    g = np.empty(d)
    Px = np.empty(d)
    for r in range(n):
        # GMR f(ξ) = s_v Σ_k h_k (μ_k^y + W_k (x − μ_k^x)), x = (ξ − ξ*)/s_x
        for i in range(d):
            xs[i] = (X[r, i] - target[i]) / s_x
        top = -np.inf
        for k in range(K):
            z2 = 0.0
            for j in range(2 * d):
                p = 0.0
                for i in range(d):
                    p += (xs[i] - mu_in[k, i]) * maps[k, i, j]
                if j < d:
                    z2 += p * p
                else:
                    means[k, j - d] = p + mu_out[k, j - d]
            logp[k] = log_norms[k] - 0.5 * z2
            if logp[k] > top:
                top = logp[k]
        if not math.isfinite(top):
            ok[r] = False
            continue
        total = 0.0
        for k in range(K):
            logp[k] = math.exp(logp[k] - top)
            total += logp[k]
        for i in range(d):
            m = 0.0
            for k in range(K):
                if logp[k] > 0.0:
                    m += logp[k] * means[k, i]
            f[i] = s_v * m / total
        # the WSAQF on the row's direction x̃ = (ξ − ξ*)/s, s = max|ξ − ξ*|: V = s²Ṽ, ∇V = s∇̃
        s = 0.0
        for i in range(d):
            s = max(s, abs(X[r, i] - target[i]))
        if s == 0.0:
            s = 1.0
        dist2 = 0.0
        for i in range(d):
            xt[i] = (X[r, i] - target[i]) / s
            dist2 += xt[i] * xt[i]
        vt = 0.0
        for i in range(d):
            q = 0.0
            for j in range(d):
                q += xt[j] * P0[j, i]
            vt += xt[i] * q
            g[i] = 2.0 * q
        for l in range(L):
            psi = 0.0
            for i in range(d):
                q = 0.0
                for j in range(d):
                    q += P[l, i, j] * xt[j]
                Px[i] = s * q
                psi += xt[i] * Px[i] - c[l, i] * xt[i]
            if psi > 0.0:
                vt += psi * psi
                for i in range(d):
                    g[i] += 2.0 * psi * (2.0 * Px[i] - c[l, i])
        # the rate ρ(V) at V = s² Ṽ and the command with its decay term
        qv = max(vt * s * s / v_data, v_floor)
        rate = rho0 * (max(qv, 1e-300) ** -beta if qv < 1.0 else qv ** gamma)
        gn = 0.0
        for i in range(d):
            gn += g[i] * g[i]
        gn = math.sqrt(gn)
        if not gn > 0.0:
            gn = 1.0
        excess = 0.0
        for i in range(d):
            excess += g[i] / gn * f[i]
        excess += rate * (vt * s) / gn
        if excess > 0.0:
            phi = 1.0
        elif excess < -math.pi / tau:
            phi = 0.0
        else:
            phi = 0.5 * (1.0 + math.cos(tau * excess))
        dist = s * math.sqrt(dist2)
        gain = phi * (excess + kappa_xi * math.exp(-sigma_xi * dist))
        for i in range(d):
            out[r, i] = 0.0 if dist == 0.0 else f[i] - gain * g[i] / gn
            if not math.isfinite(out[r, i]):
                ok[r] = False
    return ok
