"""Incremental refinement of a learned dynamical system: GMR + LWPR + stabilizer (Eq. 8).

The report's SEDS-II combines a base dynamical system g(ξ) learned offline (GMR on the
demonstrations, or SEDS) with a correction l(ξ) learned online by LWPR from a teacher's
interventions, and makes the sum globally asymptotically stable at the target with the
stabilizing command u of Eqs. 4-7 (:mod:`ds.stabilizer`):

    ξ̇ = g(ξ) + l(ξ) + u(ξ, g(ξ) + l(ξ))                                   (Eq. 8)

Initially l ≡ 0. A correction sample (ξ, ξ̇_imposed) — the velocity the teacher imposed at
ξ — trains l on the residual ξ̇_imposed − g(ξ), so that g + l reproduces the imposed motion
where the teacher intervened and LWPR's locality leaves g untouched elsewhere (where no
receptive field is active l is exactly 0). Because u stabilizes *any* continuous field,
the composite stays stable whatever the correction learned.

Several corrections can be kept side by side, one per named context (one per container,
say); ``context=None`` (or ``use_correction=False``) retrieves the base behaviour g + u(g).

:class:`GMRDynamics` is the report's base model: GMR on the joint density of [ξ, ξ̇]
(:class:`probmp.gmm.GaussianMixture`), ξ̇ = E[ξ̇ | ξ].
"""

from __future__ import annotations

import numpy as np

from probmp.regression.lwpr import LWPR
from ds.stabilizer import Stabilized, as_field, euler_rollout
from probmp import io as _io
from probmp.gmm import GaussianMixture
from probmp.validation import check_array, check_demos, check_positive

__all__ = ["GMRDynamics", "IncrementalDS"]


@_io.register
class GMRDynamics:
    """First-order DS by Gaussian mixture regression, ξ̇ = E[ξ̇ | ξ] (Calinon et al.).

    Not stable by construction: wrap it in :class:`ds.stabilizer.Stabilized` or
    :class:`IncrementalDS`.

    Parameters
    ----------
    n_components : int
        Number of Gaussians (the report's WAM experiment uses 7).
    reg_covar : float
        Added to the covariance diagonals in EM.
    max_iter, n_init : int
        EM iterations and restarts.
    random_state : None, int or Generator

    Attributes
    ----------
    gmm_ : probmp.gmm.GaussianMixture
        Joint mixture over [ξ, ξ̇] (2d dimensions).
    target_ : ndarray (d,)
        Mean end point of the demonstrations.
    n_dims_ : int
    """

    def __init__(self, n_components=7, reg_covar=1e-6, max_iter=200, n_init=1, random_state=None):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.random_state = random_state

    def fit(self, X, Xdot):
        """Fit on demonstrations.

        Parameters
        ----------
        X : list of (n_steps, d) arrays, or (n, d) array
            Positions.
        Xdot : same structure as X
            Velocities.

        Returns
        -------
        self
        """
        if isinstance(X, np.ndarray) and X.ndim == 2:
            X, Xdot = [X], [Xdot]
        Xs = check_demos(X, "X")
        Vs = check_demos(Xdot, "Xdot", n_dims=Xs[0].shape[1])
        if len(Xs) != len(Vs) or any(a.shape != b.shape for a, b in zip(Xs, Vs)):
            raise ValueError("X and Xdot must hold the same number of samples in the same shapes")
        data = np.concatenate([np.hstack([a, b]) for a, b in zip(Xs, Vs)])
        self.gmm_ = GaussianMixture(n_components=self.n_components, reg_covar=self.reg_covar,
                                    max_iter=self.max_iter, n_init=self.n_init,
                                    random_state=self.random_state).fit(data)
        self.n_dims_ = Xs[0].shape[1]
        self.target_ = np.mean([a[-1] for a in Xs], axis=0)
        return self

    def predict(self, X):
        """Velocities ξ̇ = E[ξ̇ | ξ], X (n, d) -> (n, d)."""
        if not hasattr(self, "gmm_"):
            raise ValueError("GMRDynamics is not fitted: call fit first")
        X = check_array(X, "X")
        if X.ndim == 1:
            X = X[None]
        d = self.n_dims_
        if X.ndim != 2 or X.shape[1] != d:
            raise ValueError(f"X must have shape (n, {d}), got {X.shape}")
        return self.gmm_.regress(X, np.arange(d), np.arange(d, 2 * d))

    def to_state(self):
        entry, arrays = _io.pack(self.gmm_, "gmm")
        params = {"n_components": self.n_components, "reg_covar": self.reg_covar, "max_iter": self.max_iter,
                  "n_init": self.n_init, "gmm": entry}
        arrays["target"] = self.target_
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(params["n_components"], params["reg_covar"], params["max_iter"], params["n_init"])
        model.gmm_ = _io.unpack(params["gmm"], arrays, "gmm")
        model.target_ = np.asarray(arrays["target"], dtype=float)
        model.n_dims_ = model.target_.shape[0]
        return model


_DEFAULT_LWPR = {"init_D": 25.0, "w_gen": 0.2, "init_alpha": 100.0, "diag_only": True}


@_io.register
class IncrementalDS:
    """ξ̇ = g(ξ) + l_c(ξ) + u(ξ, g + l_c): a base DS refined online by LWPR corrections.

    Parameters
    ----------
    base : fitted model with ``predict`` (e.g. :class:`GMRDynamics`, ``ds.seds.SEDS``) or callable
        The base behaviour g, (n, d) -> (n, d). Saving needs a registered probmp model.
    target : array_like (d,), optional
        ξ*; by default ``base.target_``.
    kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau : float
        Parameters of the stabilizing command (:class:`ds.stabilizer.Stabilized`).
    fade_activation : float or None
        Locality of the corrections. LWPR's prediction is a normalised weighted mean of its
        local models, so it does not vanish away from the data (the nearest receptive
        field's linear model extrapolates). The correction is therefore multiplied by
        smoothstep((w_max − a/4) / (3a/4)), a = ``fade_activation`` and w_max the largest
        receptive-field activation at ξ: l = 0 where no RF is active above a/4 (far from
        where the teacher intervened), the LWPR prediction where one is active above a.
        None uses LWPR's prediction unchanged.
    lwpr_params : dict, optional
        Keyword arguments of :class:`probmp.regression.lwpr.LWPR` for every correction (``n_in`` and
        ``n_out`` are d). Default ``{"init_D": 25, "w_gen": 0.2, "init_alpha": 100}``;
        use ``norm_in`` to express ``init_D`` in the units of ξ.

    Attributes
    ----------
    corrections : list of str
        Names of the trained corrections.
    """

    def __init__(self, base, target=None, kappa_xi=0.1, kappa_xidot=0.1, sigma_xi=1.0, sigma_xidot=1.0,
                 tau=10.0, lwpr_params=None, fade_activation=0.2):
        self.base = base
        self.fade_activation = None if fade_activation is None else check_positive(fade_activation, "fade_activation")
        self._g = as_field(base, "base")
        if target is None:
            target = getattr(base, "target_", None)
            if target is None:
                raise ValueError("target must be given when base has no target_ attribute")
        self.target = check_array(target, "target", ndim=1)
        self.kappa_xi, self.kappa_xidot = kappa_xi, kappa_xidot
        self.sigma_xi, self.sigma_xidot, self.tau = sigma_xi, sigma_xidot, tau
        self._stab = Stabilized(self._g, self.target, kappa_xi=kappa_xi, kappa_xidot=kappa_xidot,
                                sigma_xi=sigma_xi, sigma_xidot=sigma_xidot, tau=tau)
        self.lwpr_params = dict(_DEFAULT_LWPR if lwpr_params is None else lwpr_params)
        for key in ("n_in", "n_out"):
            if key in self.lwpr_params:
                raise ValueError(f"lwpr_params must not set {key}: it is the dimension of the DS")
        LWPR(self.n_dims, self.n_dims, **self.lwpr_params)._setup()  # validates the parameters now
        self._lwpr: dict[str, LWPR] = {}

    @property
    def n_dims(self):
        return self.target.shape[0]

    @property
    def corrections(self):
        return list(self._lwpr)

    def correction_model(self, context="default"):
        """The LWPR model l of ``context``."""
        self._check_context(context, must_exist=True)
        return self._lwpr[context]

    def _check_context(self, context, must_exist):
        if not isinstance(context, str) or not context:
            raise TypeError(f"context must be a non-empty string, got {context!r}")
        if must_exist and context not in self._lwpr:
            raise ValueError(f"context {context!r} has no correction; known: {sorted(self._lwpr)}")

    def _check_X(self, X, name):
        X = check_array(X, name)
        if X.ndim == 1:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != self.n_dims:
            raise ValueError(f"{name} must have shape (n, {self.n_dims}), got {X.shape}")
        return X

    def base_velocity(self, X):
        """g(ξ), X (n, d) -> (n, d)."""
        X = self._check_X(X, "X")
        return np.asarray(self._g(X), dtype=float).reshape(X.shape)

    def correction(self, X, context="default"):
        """l(ξ) of ``context`` (zeros for a context without data), X (n, d) -> (n, d)."""
        X = self._check_X(X, "X")
        self._check_context(context, must_exist=False)
        if context not in self._lwpr:
            return np.zeros_like(X)
        if self.fade_activation is None:
            return self._lwpr[context].predict(X)
        L, w = self._lwpr[context].predict(X, return_max_activation=True)
        u = np.clip((w - 0.25 * self.fade_activation) / (0.75 * self.fade_activation), 0.0, 1.0)
        return L * (u * u * (3.0 - 2.0 * u))

    def update(self, x, xdot_imposed, context="default"):
        """Train the correction of ``context`` with one imposed velocity.

        Parameters
        ----------
        x : array_like (d,)
        xdot_imposed : array_like (d,)
            Velocity the teacher imposed at x; l learns xdot_imposed − g(x).
        context : str

        Returns
        -------
        self
        """
        x = check_array(x, "x", shape=(self.n_dims,))
        v = check_array(xdot_imposed, "xdot_imposed", shape=(self.n_dims,))
        return self.add_correction(x[None], v[None], context=context)

    def add_correction(self, X, Xdot_imposed, context="default"):
        """Train the correction of ``context`` on imposed velocities, in the order given.

        Parameters
        ----------
        X : array_like (n, d)
        Xdot_imposed : array_like (n, d)
        context : str

        Returns
        -------
        self
        """
        self._check_context(context, must_exist=False)
        X = self._check_X(X, "X")
        V = check_array(Xdot_imposed, "Xdot_imposed", shape=X.shape)
        if context not in self._lwpr:
            self._lwpr[context] = LWPR(self.n_dims, self.n_dims, **self.lwpr_params)
        self._lwpr[context].update_batch(X, V - self.base_velocity(X))
        return self

    def remove_correction(self, context):
        """Forget the correction of ``context``."""
        self._check_context(context, must_exist=True)
        del self._lwpr[context]
        return self

    def unstabilized(self, X, context="default", use_correction=True):
        """f = g + l (without the command u), X (n, d) -> (n, d)."""
        X = self._check_X(X, "X")
        f = self.base_velocity(X)
        if use_correction and context is not None:
            f = f + self.correction(X, context)
        return f

    def predict(self, X, context="default", use_correction=True, xi_dot=None):
        """ξ̇ of Eq. 8.

        Parameters
        ----------
        X : array_like (n, d) or (d,)
        context : str or None
            Which correction to add; None retrieves the base behaviour.
        use_correction : bool
            False also retrieves the base behaviour.
        xi_dot : array_like (n, d), optional
            Measured velocity for the κ_ξ̇ term of the command (default g + l).

        Returns
        -------
        ndarray (n, d)
        """
        X = self._check_X(X, "X")
        f = self.unstabilized(X, context, use_correction)
        u, _ = self._stab.command(X, f, xi_dot)
        return f + u

    __call__ = predict

    def lyapunov_derivative(self, X, context="default", use_correction=True):
        """V̇ = (ξ − ξ*)ᵀ ξ̇ for V = ½‖ξ − ξ*‖², shape (n,)."""
        X = self._check_X(X, "X")
        return np.einsum("ij,ij->i", X - self.target, self.predict(X, context, use_correction))

    def rollout(self, x0, dt=0.01, n_steps=1000, context="default", use_correction=True):
        """Explicit-Euler rollout(s) of Eq. 8; x0 (d,) or (m, d) -> (n_steps + 1, d) or (m, n_steps + 1, d)."""
        return euler_rollout(lambda X: self.predict(X, context, use_correction), x0, self.n_dims, dt, n_steps)

    # ----------------------------------------------------------------- model io
    def to_state(self):
        base_entry, arrays = _io.pack(self.base, "base")
        lwpr = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.lwpr_params.items()}
        params = {"kappa_xi": self.kappa_xi, "kappa_xidot": self.kappa_xidot, "sigma_xi": self.sigma_xi,
                  "sigma_xidot": self.sigma_xidot, "tau": self.tau, "lwpr_params": lwpr, "base": base_entry,
                  "fade_activation": self.fade_activation,
                  "contexts": []}
        arrays["target"] = self.target
        for i, (name, model) in enumerate(self._lwpr.items()):
            entry, arr = _io.pack(model, f"ctx{i}")
            params["contexts"].append({"name": name, "model": entry})
            arrays.update(arr)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        base = _io.unpack(params["base"], arrays, "base")
        lwpr = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v)
                for k, v in params["lwpr_params"].items()}
        model = cls(base, target=arrays["target"], kappa_xi=params["kappa_xi"], kappa_xidot=params["kappa_xidot"],
                    sigma_xi=params["sigma_xi"], sigma_xidot=params["sigma_xidot"], tau=params["tau"],
                    lwpr_params=lwpr, fade_activation=params["fade_activation"])
        for i, ctx in enumerate(params["contexts"]):
            model._lwpr[ctx["name"]] = _io.unpack(ctx["model"], arrays, f"ctx{i}")
        return model
