"""Intrinsic plasticity (IP): adapting each hidden unit's gain and bias so that its output
distribution on the inputs approaches a target distribution.

A unit computes ``y = f(a s + b)`` from its synaptic sum ``s`` with gain ``a`` and bias
``b``; IP changes only ``a`` and ``b``.

* **Online** (:func:`ip_online`), stochastic gradient descent on the Kullback–Leibler
  divergence between the unit's output distribution and the target, one sample at a time:

  - logistic ``f`` and an exponential target of mean ``μ`` (Triesch 2005)::

        Δb = η (1 − (2 + 1/μ) y + y²/μ),      Δa = η/a + s Δb;

  - ``tanh`` and a Gaussian target of mean ``μ`` and deviation ``σ`` (Schrauwen,
    Wardermann, Verstraeten, Steil & Stroobandt 2008)::

        Δb = −η (−μ/σ² + (y/σ²)(2σ² + 1 − y² + μ y)),      Δa = η/a + s Δb.

* **Batch** (:func:`ip_batch`, Neumann & Steil 2011, for extreme learning machines): per unit,
  the sorted synaptic sums over the training inputs are mapped by least squares onto
  ``f⁻¹`` of the sorted target samples — here the target's quantiles at
  ``(k + ½)/n``, so the result is deterministic — which gives ``(a, b)`` in closed form.

The targets (:func:`target_quantiles`): for logistic units the exponential distribution of
mean ``μ`` truncated to the unit interval, for ``tanh`` the Gaussian ``N(μ, σ²)`` truncated to
(−1, 1). :func:`target_moments` gives the mean and variance of the target
that the tests and the benchmark compare the units' outputs against.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit, ndtr, ndtri

from probmp.validation import MAX_ELEMENTS, check_array, check_float, check_int, check_positive

__all__ = ["ACTIVATIONS", "BATCH_IP_REFINE", "activate", "activation_derivative", "default_target", "target_quantiles",
           "target_moments", "ip_online", "ip_step", "ip_batch"]

ACTIVATIONS = ("tanh", "logistic")

def _check_activation(activation):
    if activation not in ACTIVATIONS:   # (a str compare: cheap enough for the per-sample paths)
        raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
    return activation


#: Gauss–Newton steps in output space that the learners add to the batch IP fit (:func:`ip_batch`).
BATCH_IP_REFINE = 3


def activate(x, activation, out=None):
    """``f(x)`` elementwise: ``tanh`` or the logistic function (a new array, or into ``out``,
    which may be ``x`` itself).

    ``tanh(x) = 1 − 2 / (exp(2x) + 1)``, evaluated so (it is faster than ``np.tanh``; equal to
    it within 4e-16). ``x`` is not checked (a per-sample path): NaN propagates."""
    if activation != "tanh":
        if activation != "logistic":
            _check_activation(activation)
        return expit(x) if out is None else expit(x, out=out)
    E = np.multiply(x, 2.0, out=out)
    with np.errstate(over="ignore"):
        np.exp(E, out=E)
    E += 1.0
    np.divide(-2.0, E, out=E)
    E += 1.0
    return E


def activation_derivative(y, activation):
    """``f'`` expressed through the output ``y = f(x)``."""
    if activation == "tanh":
        return 1.0 - y * y
    if activation != "logistic":
        _check_activation(activation)
    return y * (1.0 - y)


def default_target(activation, mean=None, std=None):
    """The target's ``(mean, std)`` with the defaults filled in: logistic μ = 0.2 (std unused,
    the exponential's deviation equals its mean); tanh μ = 0, σ = 0.3. A given mean must be
    finite (> 0 for logistic) and a given std finite and > 0."""
    _check_activation(activation)
    if activation == "logistic":
        return (0.2 if mean is None else check_positive(mean, "mean")), None
    mean = 0.0 if mean is None else check_float(mean, "mean")
    return mean, (0.3 if std is None else check_positive(std, "std"))


def target_quantiles(p, activation, mean, std=None):
    """Quantiles of the IP target distribution at probabilities ``p`` (in (0, 1)).

    Parameters
    ----------
    p : ndarray (k,)
    activation : {"tanh", "logistic"}
    mean, std : float
        Target mean; deviation (tanh only).

    Returns
    -------
    ndarray (k,)
    """
    _check_activation(activation)
    p = check_array(p, "p", min_rows=0)
    if np.any(p <= 0.0) or np.any(p >= 1.0):
        raise ValueError("p must lie in the open interval (0, 1)")
    mean, std = default_target(activation, mean, std)
    if activation == "logistic":
        return -mean * np.log1p(-p * -np.expm1(-1.0 / mean))
    lo, hi = ndtr((-1.0 - mean) / std), ndtr((1.0 - mean) / std)
    return np.clip(mean + std * ndtri(lo + p * (hi - lo)), -1.0 + 1e-12, 1.0 - 1e-12)


def target_moments(activation, mean=None, std=None):
    """Mean and variance of the target distribution (as :func:`target_quantiles` defines it)."""
    mean, std = default_target(activation, mean, std)
    q = target_quantiles((np.arange(200000) + 0.5) / 200000, activation, mean, std)
    return float(q.mean()), float(q.var())


def _inverse(t, activation):
    return np.arctanh(t) if activation == "tanh" else np.log(t) - np.log1p(-t)


def ip_online(S, gain, bias, activation, mean=None, std=None, learning_rate=1e-3, n_epochs=1, rng=None):
    """Online IP over the rows of ``S``, for every unit at once.

    Parameters
    ----------
    S : ndarray (n, N)
        Synaptic sums of the N units for n inputs.
    gain, bias : ndarray (N,)
        Starting gains and biases (not modified).
    activation : {"tanh", "logistic"}
    mean, std : float, optional
        Target (:func:`default_target`).
    learning_rate : float
    n_epochs : int
        Passes over the rows.
    rng : numpy Generator, optional
        Shuffles the rows each epoch; in the given order when None.

    Returns
    -------
    gain, bias : ndarray (N,)
    """
    mean, std = default_target(activation, mean, std)
    S = check_array(S, "S", ndim=2)
    N = S.shape[1]
    a = check_array(gain, "gain", shape=(N,)).copy()
    b = check_array(bias, "bias", shape=(N,)).copy()
    learning_rate = check_positive(learning_rate, "learning_rate")
    n_epochs = check_int(n_epochs, "n_epochs", minimum=0, maximum=MAX_ELEMENTS // max(S.size, 1))
    n = S.shape[0]
    for _ in range(n_epochs):
        order = range(n) if rng is None else rng.permutation(n)
        for i in order:
            s = S[i]
            ip_step(s, activate(a * s + b, activation), a, b, activation, mean, std, learning_rate)
    return a, b


def ip_step(s, y, a, b, activation, mean, std, learning_rate):
    """One online IP update of gains ``a`` and biases ``b`` (N,), in place, from the units'
    synaptic sums ``s`` (N,) and outputs ``y = f(a s + b)`` (N,); ``mean``, ``std`` as
    :func:`default_target` returns them. The per-sample step of :func:`ip_online`, which
    checks the arrays once: only the activation's name is checked here."""
    eta = float(learning_rate)
    if activation == "logistic":
        db = eta * (1.0 - (2.0 + 1.0 / mean) * y + y * y / mean)
    elif activation != "tanh":
        _check_activation(activation)
    else:
        v = std * std
        db = -eta * (-mean / v + (y / v) * (2.0 * v + 1.0 - y * y + mean * y))
    a += eta / a + s * db
    b += db


def ip_batch(S, activation, mean=None, std=None, refine=0):
    """Batch IP: per unit, the least-squares ``(a, b)`` with ``a s_(k) + b ≈ f⁻¹(t_(k))``,
    ``s_(k)`` the sorted synaptic sums and ``t_(k)`` the target quantiles (Neumann & Steil),
    then, with ``refine > 0``, that many Gauss–Newton steps on the same fit in output space,
    ``Σ_k (f(a s_(k) + b) − t_(k))²`` (the fit in ``f⁻¹`` space weighs the saturated tails most;
    in output space the outputs' distribution is matched more closely).

    Parameters
    ----------
    S : ndarray (n, N)
        Synaptic sums of the N units for the n training inputs.
    activation : {"tanh", "logistic"}
    mean, std : float, optional
        Target (:func:`default_target`).
    refine : int
        Gauss–Newton steps in output space after the closed-form fit.

    Returns
    -------
    gain, bias : ndarray (N,)
        A unit whose sums do not vary keeps gain 1 and gets the bias of the target's median.
    """
    mean, std = default_target(activation, mean, std)
    S = check_array(S, "S", ndim=2)
    refine = check_int(refine, "refine", minimum=0, maximum=1000)
    n = S.shape[0]
    z = _inverse(target_quantiles((np.arange(n) + 0.5) / n, activation, mean, std), activation)
    Ss = np.sort(S, axis=0)
    s_mean = Ss.mean(axis=0)
    Sc = Ss - s_mean
    var = np.einsum("ij,ij->j", Sc, Sc)
    cov = Sc.T @ (z - z.mean())
    flat = var <= 1e-300
    gain = np.where(flat, 1.0, cov / np.where(flat, 1.0, var))
    bias = z.mean() - gain * s_mean
    if np.any(flat):
        bias[flat] = float(np.median(z)) - s_mean[flat]
    t = target_quantiles((np.arange(n) + 0.5) / n, activation, mean, std)[:, None]
    for _ in range(refine):
        y = activate(Ss * gain + bias, activation)
        d = activation_derivative(y, activation)
        r = y - t
        d2 = d * d
        A11, A12, A22 = np.einsum("ij,ij->j", d2, Ss * Ss), np.einsum("ij,ij->j", d2, Ss), d2.sum(axis=0)
        g1, g2 = np.einsum("ij,ij->j", d * r, Ss), (d * r).sum(axis=0)
        det = A11 * A22 - A12 * A12
        ok = ~flat & (det > 1e-300)
        det = np.where(ok, det, 1.0)
        gain = gain - np.where(ok, (A22 * g1 - A12 * g2) / det, 0.0)
        bias = bias - np.where(ok, (A11 * g2 - A12 * g1) / det, 0.0)
    return gain, bias
