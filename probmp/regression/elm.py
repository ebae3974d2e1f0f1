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

from ._random_features import FIT_BLOCK, RandomFeatureRegressor
from ._random_features_kernels import hidden_block_stats, hidden_layer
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

    def _has_fast_stats(self):
        return True

    def _readout_stats(self, U, Yc, weights):
        W_in, c, gain, bias = (np.ascontiguousarray(weights[k], dtype=float) for k in ("W_in", "c", "gain", "bias"))
        U = np.ascontiguousarray(U, dtype=float)
        Yc = np.ascontiguousarray(Yc, dtype=float)
        logistic = self.activation == "logistic"
        n, N = U.shape[0], W_in.shape[1]
        F = np.empty((min(n, FIT_BLOCK), N))
        shift, sums = np.empty(N), np.zeros(N)
        HtY_t, G = np.zeros((Yc.shape[1], N)), np.zeros((N, N))
        for i in range(0, n, FIT_BLOCK):
            F = F[:min(FIT_BLOCK, n - i)]
            hidden_block_stats(U[i:i + FIT_BLOCK], W_in, c, gain, bias, logistic, shift, Yc[i:i + FIT_BLOCK], F,
                               sums, HtY_t, i == 0)
            G += F.T @ F
        return G, HtY_t.T.copy(), sums, shift

    def _hidden(self, U, weights, jacobian=False):
        W_in, c, gain, bias = weights["W_in"], weights["c"], weights["gain"], weights["bias"]
        if not jacobian:  # the compiled layer (the numpy lines below are its reference)
            H = np.empty((U.shape[0], W_in.shape[1]))
            hidden_layer(np.ascontiguousarray(U, dtype=float), np.ascontiguousarray(W_in, dtype=float),
                         np.ascontiguousarray(c, dtype=float), np.ascontiguousarray(gain, dtype=float),
                         np.ascontiguousarray(bias, dtype=float), self.activation == "logistic", H)
            return H
        H = self._hidden_numpy(U, weights)
        D = activation_derivative(H, self.activation) * gain          # (n, N)
        return H, D[:, None, :] * W_in[None, :, :]

    def _hidden_numpy(self, U, weights):
        """The hidden states ``f(gain ⊙ (U W_in + c) + bias)`` (n, N) of standardised inputs ``U``
        (n, n_in) in numpy: the reference of the compiled layer
        (:func:`probmp.regression._random_features_kernels.hidden_layer`), which agrees with it
        to a few units in the last place (``tests/test_elm.py``). ``weights``: the dict of
        ``W_in``, ``c``, ``gain``, ``bias``."""
        S = U @ weights["W_in"]
        S += weights["c"]
        S *= weights["gain"]
        S += weights["bias"]
        return activate(S, self.activation, out=S)
