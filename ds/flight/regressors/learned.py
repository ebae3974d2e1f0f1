"""Learned flight regressors: adapters of GMR, GPR, SVR, LWPR and the echo-state network
(protocol: :mod:`ds.flight.regressors`)."""

from __future__ import annotations

import numpy as np

from ds.flight.regressors.base import FlightRegressor, subsample
from probmp import io
from probmp.validation import check_fitted, check_random_state

__all__ = ["GMRRegressor", "GPRRegressor", "SVRRegressor", "LWPRRegressor", "ESNRegressor"]


@io.register
class GMRRegressor(FlightRegressor):
    """Gaussian mixture regression (:class:`probmp.gmm.GaussianMixture` on ``[X, Y]``).

    Parameters
    ----------
    n_components, reg_covar, n_init, max_iter : GaussianMixture's
    options : dict, optional
        Further keyword arguments of GaussianMixture.
    random_state : None, int or Generator
    """

    def __init__(self, n_components=10, reg_covar=1e-4, n_init=1, max_iter=200, options=None, random_state=None):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.max_iter = max_iter
        self.options = options
        self.random_state = random_state

    def fit(self, X, Y):
        from probmp.gmm import GaussianMixture
        X, Y = self._check_xy(X, Y)
        self.gmm_ = GaussianMixture(n_components=self.n_components, reg_covar=self.reg_covar, n_init=self.n_init,
                                    max_iter=self.max_iter, random_state=self.random_state,
                                    **(self.options or {})).fit(np.hstack([X, Y]))
        self._prepare()
        return self

    def _prepare(self):
        d = self.n_features_in_
        self._in, self._out = np.arange(d), np.arange(d, d + self.n_outputs_)

    def predict(self, X):
        self._check_fitted()
        return self.gmm_.regress(X, self._in, self._out)

    def _fitted_state(self):
        entry, arrays = io.pack(self.gmm_, "gmm")
        return {"gmm": entry}, arrays

    def _load_fitted(self, params, arrays):
        self.gmm_ = io.unpack(params["gmm"], arrays, "gmm")
        self._prepare()


@io.register
class GPRRegressor(FlightRegressor):
    """Gaussian-process regression (scikit-learn), fitted on a random subset.

    Kernel ``c · RBF(ℓ (n_in,)) + white noise``, hyperparameters by maximum likelihood
    (one optimiser start, from smooth length scales). Predictions are the posterior mean
    ``k(X, X_train) α`` from the named fields (as scikit-learn computes it).

    Parameters
    ----------
    max_samples : int
    random_state : None, int or Generator

    Attributes
    ----------
    X_train_ : ndarray (m, n_in)
    alpha_ : ndarray (m, n_out)
        ``(K + σ² I)⁻¹ Y_train``.
    constant_value_, noise_level_ : float
    length_scale_ : ndarray (n_in,)
    """

    def __init__(self, max_samples=600, random_state=None):
        self.max_samples = max_samples
        self.random_state = random_state

    def fit(self, X, Y):
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
        X, Y = self._check_xy(X, Y)
        rng = check_random_state(self.random_state)
        X, Y = subsample(X, Y, self.max_samples, rng)
        # start smooth (length scales ~3 std): from 1 std the optimiser can fall into the
        # "everything is noise" optimum on small subsets
        kernel = ConstantKernel(1.0, (1e-2, 1e2)) * RBF(np.full(X.shape[1], 3.0), (0.1, 1e3)) + WhiteKernel(1e-2, (1e-6, 1.0))
        seed = int(rng.integers(2 ** 31))
        gp = GaussianProcessRegressor(kernel, random_state=seed, n_restarts_optimizer=0).fit(X, Y)
        hp = gp.kernel_.get_params()
        self.constant_value_ = float(hp["k1__k1__constant_value"])
        self.length_scale_ = np.array(hp["k1__k2__length_scale"], dtype=float).reshape(-1)
        self.noise_level_ = float(hp["k2__noise_level"])
        self.X_train_, self.alpha_ = gp.X_train_, gp.alpha_
        self._prepare()
        return self

    def _prepare(self):
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
        ls = self.length_scale_ if len(self.length_scale_) > 1 else float(self.length_scale_[0])
        self.kernel_ = ConstantKernel(self.constant_value_, "fixed") * RBF(ls, "fixed") + WhiteKernel(self.noise_level_, "fixed")

    def predict(self, X):
        check_fitted(self, "alpha_")
        return self.kernel_(X, self.X_train_) @ self.alpha_

    def _fitted_state(self):
        return ({"constant_value": self.constant_value_, "noise_level": self.noise_level_},
                {"X_train": self.X_train_, "alpha": self.alpha_, "length_scale": self.length_scale_})

    def _load_fitted(self, params, arrays):
        self.constant_value_, self.noise_level_ = float(params["constant_value"]), float(params["noise_level"])
        self.X_train_, self.alpha_, self.length_scale_ = arrays["X_train"], arrays["alpha"], arrays["length_scale"]
        self._prepare()


@io.register
class SVRRegressor(FlightRegressor):
    """ε-support-vector regression (scikit-learn, RBF kernel), one per output, on a
    random subset.

    ``γ`` is scikit-learn's ``"scale"``: ``1 / (n_in Var(X))``. Predictions are the
    kernel expansions ``Σ_i c_i exp(-γ |x - s_i|²) + b`` from the named fields.

    Parameters
    ----------
    C, epsilon : float
    max_samples : int
    random_state : None, int or Generator

    Attributes
    ----------
    gamma_ : float
    support_vectors_ : list of ndarray (m_j, n_in)
    dual_coef_ : list of ndarray (m_j,)
    intercept_ : ndarray (n_out,)
    """

    def __init__(self, C=10.0, epsilon=0.05, max_samples=1500, random_state=None):
        self.C = C
        self.epsilon = epsilon
        self.max_samples = max_samples
        self.random_state = random_state

    def fit(self, X, Y):
        from sklearn.svm import SVR
        X, Y = self._check_xy(X, Y)
        X, Y = subsample(X, Y, self.max_samples, check_random_state(self.random_state))
        var = X.var()
        self.gamma_ = float(1.0 / (X.shape[1] * var) if var != 0 else 1.0)  # gamma="scale"
        svrs = [SVR(C=float(self.C), epsilon=float(self.epsilon), gamma=self.gamma_).fit(X, Y[:, j]) for j in range(Y.shape[1])]
        self.support_vectors_ = [m.support_vectors_ for m in svrs]
        self.dual_coef_ = [m.dual_coef_[0] for m in svrs]
        self.intercept_ = np.array([m.intercept_[0] for m in svrs])
        return self

    def predict(self, X):
        check_fitted(self, "intercept_")
        from scipy.spatial.distance import cdist
        out = np.empty((len(X), len(self.intercept_)))
        for j, (S, c) in enumerate(zip(self.support_vectors_, self.dual_coef_)):
            out[:, j] = np.exp(-self.gamma_ * cdist(X, S, "sqeuclidean")) @ c + self.intercept_[j]
        return out

    def _fitted_state(self):
        arrays = {"intercept": self.intercept_}
        for j, (S, c) in enumerate(zip(self.support_vectors_, self.dual_coef_)):
            arrays[f"output{j}/support_vectors"], arrays[f"output{j}/dual_coef"] = S, c
        return {"gamma": self.gamma_}, arrays

    def _load_fitted(self, params, arrays):
        self.gamma_ = float(params["gamma"])
        self.intercept_ = arrays["intercept"]
        self.support_vectors_ = [arrays[f"output{j}/support_vectors"] for j in range(len(self.intercept_))]
        self.dual_coef_ = [arrays[f"output{j}/dual_coef"] for j in range(len(self.intercept_))]


@io.register
class LWPRRegressor(FlightRegressor):
    """Locally weighted projection regression (:class:`probmp.regression.lwpr.LWPR`),
    trained on a random subset in random order.

    Parameters
    ----------
    init_D, w_gen, init_alpha, diag_only : LWPR's
    n_epochs : int
        Passes over the data.
    max_samples : int
    options : dict, optional
        Further LWPR hyperparameters.
    random_state : None, int or Generator
    """

    def __init__(self, init_D=2.0, w_gen=0.2, init_alpha=100.0, diag_only=True, n_epochs=2, max_samples=3000,
                 options=None, random_state=None):
        self.init_D = init_D
        self.w_gen = w_gen
        self.init_alpha = init_alpha
        self.diag_only = diag_only
        self.n_epochs = n_epochs
        self.max_samples = max_samples
        self.options = options
        self.random_state = random_state

    def fit(self, X, Y):
        from probmp.regression.lwpr import LWPR
        X, Y = self._check_xy(X, Y)
        rng = check_random_state(self.random_state)
        X, Y = subsample(X, Y, self.max_samples, rng)
        order = rng.permutation(len(X))
        self.lwpr_ = LWPR(init_D=self.init_D, w_gen=self.w_gen, init_alpha=self.init_alpha, diag_only=self.diag_only,
                          **(self.options or {})).fit(X[order], Y[order], n_epochs=int(self.n_epochs))
        return self

    def predict(self, X):
        self._check_fitted()
        return self.lwpr_.predict(X)

    def _fitted_state(self):
        entry, arrays = io.pack(self.lwpr_, "lwpr")
        return {"lwpr": entry}, arrays

    def _load_fitted(self, params, arrays):
        self.lwpr_ = io.unpack(params["lwpr"], arrays, "lwpr")


@io.register
class ESNRegressor(FlightRegressor):
    """Echo-state network as a static regressor (:class:`probmp.regression.esn.EchoStateNetwork`,
    ``mode="static"``), with its analytic input Jacobian.

    Small input weights keep tanh near its polynomial regime, which suits the (mostly
    quadratic) rigid-body accelerations; two settling steps mix the units through the
    recurrent weights.

    Parameters
    ----------
    n_reservoir, spectral_radius, leak_rate, input_scaling, n_settle, ridge : EchoStateNetwork's
    options : dict, optional
        Further keyword arguments of EchoStateNetwork.
    random_state : None, int or Generator
    """

    def __init__(self, n_reservoir=150, spectral_radius=0.9, leak_rate=1.0, input_scaling=0.1, n_settle=2,
                 ridge=1e-7, options=None, random_state=None):
        self.n_reservoir = n_reservoir
        self.spectral_radius = spectral_radius
        self.leak_rate = leak_rate
        self.input_scaling = input_scaling
        self.n_settle = n_settle
        self.ridge = ridge
        self.options = options
        self.random_state = random_state

    def fit(self, X, Y):
        from probmp.regression.esn import EchoStateNetwork
        X, Y = self._check_xy(X, Y)
        self.esn_ = EchoStateNetwork(n_reservoir=self.n_reservoir, spectral_radius=self.spectral_radius,
                                     leak_rate=self.leak_rate, input_scaling=self.input_scaling,
                                     n_settle=self.n_settle, ridge=self.ridge, mode="static",
                                     random_state=self.random_state, **(self.options or {})).fit(X, Y)
        return self

    def predict(self, X):
        self._check_fitted()
        return self.esn_.evaluate_static(X)

    def predict_with_jacobian(self, X, eps=None):
        """Analytic (:meth:`probmp.regression.esn.EchoStateNetwork.evaluate_static`)."""
        self._check_fitted()
        return self.esn_.evaluate_static(X, jacobian=True)

    def predict_with_jacobian_one(self, x):
        return self.esn_.evaluate_static_one(x)

    def predict_one(self, x):
        return self.esn_.evaluate_static_one(x, jacobian=False)

    def compiled_predict_one(self):
        """:meth:`probmp.regression.esn.EchoStateNetwork.static_kernel`."""
        self._check_fitted()
        return self.esn_.static_kernel()

    def _fitted_state(self):
        entry, arrays = io.pack(self.esn_, "esn")
        return {"esn": entry}, arrays

    def _load_fitted(self, params, arrays):
        self.esn_ = io.unpack(params["esn"], arrays, "esn")
