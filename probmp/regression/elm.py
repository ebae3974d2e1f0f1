"""Extreme learning machine (ELM): a random hidden layer and a ridge-regression readout.

The inputs are standardised (``u = (x − mean) / std``), each hidden unit ``j`` computes

    s_j = u · w_j + c_j,        h_j = f(a_j s_j + b_j),

with ``w_j ~ N(0, input_scaling² I)`` and ``c_j ~ N(0, bias_scaling²)`` drawn once from
``random_state``, ``f`` = ``tanh`` or the logistic function, and gain ``a_j = 1`` and bias
``b_j = 0`` unless intrinsic plasticity (:mod:`probmp.regression.plasticity`) adapts them on
the training inputs. Only the readout ``y = h W + w_0`` is fitted, once, by ridge regression
(:func:`probmp.regression.readout.centered_ridge`: Cholesky or SVD, the penalty given or
chosen by generalised cross-validation). The input Jacobian is analytic:

    ∂y_o/∂x_k = Σ_j W_jo f'(a_j s_j + b_j) a_j w_jk / std_k.

:class:`probmp.regression._random_features.RandomFeatureRegressor` holds what the ELM and
static reservoir computing (:mod:`probmp.regression.static_reservoir`) share: parameter and
data checks, input standardisation, intrinsic plasticity's place in the fit, the readout,
prediction, the Jacobian's chain rule and model files.
"""

from __future__ import annotations

import numpy as np

from probmp import io

from ._random_features import RandomFeatureRegressor
from .plasticity import BATCH_IP_REFINE, activate, activation_derivative, default_target, ip_batch, ip_online

__all__ = ["ELM"]

@io.register
class ELM(RandomFeatureRegressor):
    """Extreme learning machine regressor (random hidden layer, ridge readout, optional IP).

    Parameters
    ----------
    n_hidden : int
        Number of hidden units.
    activation : {"tanh", "logistic"}
    input_scaling : float
        Deviation of the input weights (inputs are standardised first).
    bias_scaling : float
        Deviation of the drawn biases of the synaptic sums.
    ridge : float or "gcv"
        Ridge penalty of the readout in units of the centred hidden features' mean variance
        (so that it regularises tanh features and the narrower outputs of IP-adapted units
        alike; ``alpha_`` holds the absolute penalty), or ``"gcv"`` to choose it by
        generalised cross-validation over :data:`probmp.regression.readout.GCV_GRID` (in the
        same units).
    solver : {"cholesky", "svd"}
    ip : None, "online" or "batch"
        Intrinsic plasticity of the hidden gains and biases before the readout is fitted.
    ip_mean, ip_std : float, optional
        Target mean (and deviation, tanh) of the hidden outputs
        (:func:`probmp.regression.plasticity.default_target`).
    ip_learning_rate : float
        Online IP: learning rate η.
    ip_epochs : int
        Online IP: passes over the (shuffled) training inputs.
    random_state : None, int or Generator
    """

    def __init__(self, n_hidden=300, activation="tanh", input_scaling=1.0, bias_scaling=1.0, ridge="gcv",
                 solver="cholesky", ip=None, ip_mean=None, ip_std=None, ip_learning_rate=1e-3, ip_epochs=1,
                 random_state=None):
        self.n_hidden = n_hidden
        self.activation = activation
        self.input_scaling = input_scaling
        self.bias_scaling = bias_scaling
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

    def _draw(self, rng, n_in):
        N = int(self.n_hidden)
        W_in = float(self.input_scaling) * rng.standard_normal((n_in, N))
        c = float(self.bias_scaling) * rng.standard_normal(N)
        return {"W_in": W_in, "c": c}

    def _plasticity(self, U, weights, rng):
        S = U @ weights["W_in"] + weights["c"]
        mean, std = default_target(self.activation, self.ip_mean, self.ip_std)
        if self.ip == "batch":
            return ip_batch(S, self.activation, mean, std, BATCH_IP_REFINE)
        return ip_online(S, weights["gain"], weights["bias"], self.activation, mean, std,
                         self.ip_learning_rate, self.ip_epochs, rng)

    def _hidden(self, U, weights, jacobian=False):
        W_in, c, gain, bias = weights["W_in"], weights["c"], weights["gain"], weights["bias"]
        plain = not jacobian and np.all(gain == 1.0) and not np.any(bias)
        if plain and U.shape[0] <= 2048:  # fold c into the bias and skip the unit gain, in place
            S = U @ W_in
            S += c
            return activate(S, self.activation, out=S)
        if plain:  # blocks of rows stay in cache
            H = np.empty((U.shape[0], W_in.shape[1]))
            for i in range(0, U.shape[0], 2048):
                S = U[i:i + 2048] @ W_in
                S += c
                H[i:i + 2048] = activate(S, self.activation)
            return H
        S = U @ W_in
        S += c
        S *= gain
        S += bias
        H = activate(S, self.activation)
        if not jacobian:
            return H
        D = activation_derivative(H, self.activation) * gain          # (n, N)
        return H, D[:, None, :] * W_in[None, :, :]
