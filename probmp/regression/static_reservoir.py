"""Static reservoir computing: a sparse recurrent reservoir with the input clamped, the final
state read out by ridge regression (the static mapping learner of Neumann, Emmerich & Steil
2012), optionally with intrinsic plasticity.

The inputs are standardised; with the input ``u`` held fixed, the reservoir runs from
``h_0 = 0``:

    s_k = u W_in + c + h_{k-1} W,        h_k = f(a ⊙ s_k + b),

``W`` (N, N) sparse random with spectral radius ``spectral_radius`` (:func:`sparse_recurrent`,
shared with the echo-state network of :mod:`probmp.regression.esn`), for ``n_steps`` steps, or
— with ``tol > 0`` — until ``max|h_k − h_{k−1}| ≤ tol`` for that input (at most ``n_steps``;
each input stops on its own, so a prediction does not depend on the batch it is in). The final
state feeds the ridge readout (:mod:`probmp.regression.readout`). The Jacobian follows the
recursion: ``dh_k/du = diag(f'_k a) (W_in + dh_{k−1}/du W)`` (row form).

Intrinsic plasticity (:mod:`probmp.regression.plasticity`) adapts the gains ``a`` and biases
``b`` before the readout is fitted: ``ip="online"`` settles the reservoir on each training
input (shuffled, ``ip_epochs`` passes) and applies one step of the online rule to the settled
state — the state the readout sees, so that its distribution is the one brought to the target
(an update at every settling step would also fit the transients from ``h_0 = 0``: the final
states' variance then missed the target by 45 % after one pass on the planar-arm benchmark); ``ip="batch"`` alternates
``ip_epochs`` times between settling the reservoir on all training inputs and the batch IP fit
of each unit's final synaptic sums.
"""

from __future__ import annotations

import numpy as np

from probmp import io
from probmp.validation import MAX_ELEMENTS, check_float, check_int, check_positive

from ._random_features import RandomFeatureRegressor
from ._random_features_kernels import activate_affine
from .plasticity import BATCH_IP_REFINE, activate, activation_derivative, default_target, ip_batch, ip_step

__all__ = ["StaticReservoir", "sparse_recurrent"]


def sparse_recurrent(rng, n_units, density, spectral_radius):
    """Sparse random recurrent matrix scaled to a spectral radius.

    Draws, in this order, the mask ``rng.random((N, N)) < density`` and the standard normal
    weights ``rng.standard_normal((N, N))``, then scales by ``spectral_radius / ρ(W)``.

    Parameters
    ----------
    rng : numpy Generator
    n_units : int
    density : float
        Fraction of non-zero weights, in (0, 1].
    spectral_radius : float

    Returns
    -------
    ndarray (N, N)
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    N = check_int(n_units, "n_units", minimum=1, maximum=int(MAX_ELEMENTS ** 0.5))
    density = check_float(density, "density")
    if not 0.0 < density <= 1.0:
        raise ValueError(f"density must lie in (0, 1], got {density!r}")
    spectral_radius = check_float(spectral_radius, "spectral_radius", minimum=0.0)
    mask = rng.random((N, N)) < density
    W = np.where(mask, rng.standard_normal((N, N)), 0.0)
    radius = np.max(np.abs(np.linalg.eigvals(W))) if N > 1 else abs(W[0, 0])
    return W * (spectral_radius / radius) if radius > 0 else W


@io.register
class StaticReservoir(RandomFeatureRegressor):
    """Static reservoir computing regressor (clamped input, ridge readout, optional IP).

    Parameters
    ----------
    n_hidden : int
        Number of reservoir units.
    spectral_radius : float
        Spectral radius of the recurrent matrix.
    density : float
        Fraction of non-zero recurrent weights, in (0, 1].
    activation : {"tanh", "logistic"}
    input_scaling, bias_scaling : float
        Deviations of the input weights and of the drawn biases.
    n_steps : int
        Settling steps (the most steps when ``tol > 0``).
    tol : float
        With ``tol > 0``, an input stops settling once its state changes by at most ``tol``.
    ridge : float or "gcv"
        As :class:`probmp.regression.elm.ELM` (in units of the final states' mean variance).
    solver : {"cholesky", "svd"}
    ip : None, "online" or "batch"
    ip_mean, ip_std, ip_learning_rate : float
        As :class:`probmp.regression.elm.ELM`.
    ip_epochs : int
        Online: passes over the training inputs; batch: settle-and-fit rounds.
    random_state : None, int or Generator
    """

    _ARRAYS = RandomFeatureRegressor._ARRAYS + ("W",)

    def __init__(self, n_hidden=300, spectral_radius=0.9, density=0.1, activation="tanh", input_scaling=1.0,
                 bias_scaling=1.0, n_steps=10, tol=0.0, ridge="gcv", solver="cholesky", ip=None, ip_mean=None,
                 ip_std=None, ip_learning_rate=1e-3, ip_epochs=3, random_state=None):
        self.n_hidden = n_hidden
        self.spectral_radius = spectral_radius
        self.density = density
        self.activation = activation
        self.input_scaling = input_scaling
        self.bias_scaling = bias_scaling
        self.n_steps = n_steps
        self.tol = tol
        self.ridge = ridge
        self.solver = solver
        self.ip = ip
        self.ip_mean = ip_mean
        self.ip_std = ip_std
        self.ip_learning_rate = ip_learning_rate
        self.ip_epochs = ip_epochs
        self.random_state = random_state

    def fit(self, X, Y):
        """Draw the hidden layer, adapt it by IP (if ``ip``), fit the readout.

        Parameters
        ----------
        X : array_like (n_samples, n_features), n_samples >= 2
        Y : array_like (n_samples, n_outputs) or (n_samples,)

        Returns
        -------
        self
        """
        return self._fit_features(X, Y)

    def _check_params(self) -> None:
        super()._check_params()
        check_positive(self.spectral_radius, "spectral_radius", strict=False)
        d = check_positive(self.density, "density")
        if d > 1:
            raise ValueError(f"density must be in (0, 1], got {self.density!r}")
        check_int(self.n_steps, "n_steps", minimum=1, maximum=100_000)
        check_positive(self.tol, "tol", strict=False)

    def _draw(self, rng, n_in):
        N = int(self.n_hidden)
        W_in = float(self.input_scaling) * rng.standard_normal((n_in, N))
        c = float(self.bias_scaling) * rng.standard_normal(N)
        W = sparse_recurrent(rng, N, float(self.density), float(self.spectral_radius))
        return {"W_in": W_in, "c": c, "W": W}

    def _hidden(self, U, weights, jacobian=False, return_sums=False):
        drive = U @ weights["W_in"]
        drive += weights["c"]
        W, gain, bias = weights["W"], weights["gain"], weights["bias"]
        n, N = drive.shape
        tol = float(self.tol)
        h = np.zeros((n, N))
        S = drive
        J = np.zeros((n, U.shape[1], N)) if jacobian else None
        every = tol == 0
        logistic = self.activation == "logistic"
        gain, bias = np.ascontiguousarray(gain, dtype=float), np.ascontiguousarray(bias, dtype=float)
        active = slice(None) if every else np.arange(n)
        for _ in range(int(self.n_steps)):
            hs = h if every else h[active]
            s = hs @ W
            s += drive if every else drive[active]
            if return_sums:
                S = S.copy() if S is drive else S
                S[active] = s
            if not s.flags.c_contiguous:
                s = np.ascontiguousarray(s)
            activate_affine(s, gain, bias, logistic)     # compiled: activate(gain * s + bias) in place
            h_new = s
            if jacobian:
                D = activation_derivative(h_new, self.activation) * gain
                J[active] = (weights["W_in"][None] + J[active] @ W) * D[:, None, :]
            if every:
                h = h_new
                continue
            h[active] = h_new
            still = np.max(np.abs(h_new - hs), axis=1) > tol
            active = active[still]
            if active.size == 0:
                break
        if return_sums:
            return h, S
        return (h, J) if jacobian else h

    def _plasticity(self, U, weights, rng):
        mean, std = default_target(self.activation, self.ip_mean, self.ip_std)
        w = dict(weights)
        w["gain"], w["bias"] = weights["gain"].copy(), weights["bias"].copy()
        if self.ip == "batch":
            for _ in range(int(self.ip_epochs)):
                _, S = self._hidden(U, w, return_sums=True)
                w["gain"], w["bias"] = ip_batch(S, self.activation, mean, std, BATCH_IP_REFINE)
            return w["gain"], w["bias"]
        a, b = w["gain"], w["bias"]
        drive = U @ w["W_in"] + w["c"]
        W = w["W"]
        for _ in range(int(self.ip_epochs)):
            for i in rng.permutation(len(U)):
                h = np.zeros(len(a))
                for _ in range(int(self.n_steps)):
                    s = drive[i] + h @ W
                    h = activate(a * s + b, self.activation)
                # one step of the rule on the settled state: the outputs that the readout sees
                ip_step(s, h, a, b, self.activation, mean, std, self.ip_learning_rate)
        return a, b
