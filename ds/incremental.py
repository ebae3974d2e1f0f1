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
``IncrementalDS.fit(X, Xdot, context)`` trains a context's correction afresh from a batch,
``partial_fit(X, Xdot, context)`` continues it online (one sample or rows, in order).

:class:`GMRDynamics` is the report's base model: GMR on the joint density of [ξ, ξ̇]
(:class:`probmp.gmm.GaussianMixture`), ξ̇ = E[ξ̇ | ξ].

Both follow the dynamical-system protocol of :mod:`ds.base` (explicit Euler by default).
"""

from __future__ import annotations

import numpy as np
from sklearn.exceptions import NotFittedError

from ds.base import DynamicalSystem
from ds.stabilizer import as_field, check_lyapunov, check_points, evaluate_field, check_stabilizer_params, \
    stabilizing_command
from probmp import io as _io
from probmp.gmm import GaussianMixture
from probmp.regression.lwpr import LWPR
from probmp.validation import check_array, check_demos, check_fitted, check_int, check_positive

__all__ = ["GMRDynamics", "IncrementalDS"]


@_io.register
class GMRDynamics(DynamicalSystem):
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
    n_dims_, n_features_in_ : int
        d.
    """

    rollout_method = "euler"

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
        check_int(self.n_components, "n_components", minimum=1, maximum=len(data))
        check_int(self.max_iter, "max_iter", minimum=1, maximum=10**6)
        check_int(self.n_init, "n_init", minimum=1, maximum=1000)
        check_positive(self.reg_covar, "reg_covar", strict=False)
        self.gmm_ = GaussianMixture(n_components=self.n_components, reg_covar=self.reg_covar,
                                    max_iter=self.max_iter, n_init=self.n_init,
                                    random_state=self.random_state).fit(data)
        self.n_dims_ = self.n_features_in_ = Xs[0].shape[1]
        self.target_ = np.mean([a[-1] for a in Xs], axis=0)
        return self

    def _check_fitted(self):
        if getattr(self, "gmm_", None) is None:    # the cheap test first: predict is called per step
            check_fitted(self, "gmm_")

    def attractor(self) -> np.ndarray:
        """The mean end point of the demonstrations, shape (d,)."""
        self._check_fitted()
        return self.target_

    def predict(self, X):
        """Velocities ξ̇ = E[ξ̇ | ξ], X (n, d) -> (n, d)."""
        self._check_fitted()
        d = self.n_dims_
        X = check_points(X, d)
        return self.gmm_.regress(X, np.arange(d), np.arange(d, 2 * d))

    def to_state(self):
        self._check_fitted()
        entry, arrays = _io.pack(self.gmm_, "gmm")
        params = {"n_components": self.n_components, "reg_covar": self.reg_covar, "max_iter": self.max_iter,
                  "n_init": self.n_init, "gmm": entry}
        arrays["target"] = self.target_
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(n_components=params["n_components"], reg_covar=params["reg_covar"],
                    max_iter=params["max_iter"], n_init=params["n_init"])
        model.gmm_ = _io.unpack(params["gmm"], arrays, "gmm")
        model.target_ = np.asarray(arrays["target"], dtype=float)
        model.n_dims_ = model.n_features_in_ = model.target_.shape[0]
        return model


_DEFAULT_LWPR = {"init_D": 25.0, "w_gen": 0.2, "init_alpha": 100.0, "diag_only": True}


@_io.register
class IncrementalDS(DynamicalSystem):
    """ξ̇ = g(ξ) + l_c(ξ) + u(ξ, g + l_c): a base DS refined online by LWPR corrections.

    The constructor only stores its arguments (scikit-learn's rule); ``fit`` and
    ``partial_fit`` validate all of them (``predict`` and ``rollout`` those they use), with
    errors naming them.

    Fitted state: the model is fitted once a correction has been trained (``fit`` or
    ``partial_fit``, which set ``correction_models_``). Before that, asking for a context's
    correction (``predict``/``rollout``/``correction`` with a context) raises
    :class:`sklearn.exceptions.NotFittedError`; the base behaviour g + u(g)
    (``context=None`` or ``use_correction=False``) is available at any time, as it needs
    only a fitted ``base``. Once fitted, a context without a correction has l = 0.

    Parameters
    ----------
    base : fitted model with ``predict`` (e.g. :class:`GMRDynamics`, ``ds.seds.SEDS``) or callable
        The base behaviour g, (n, d) -> (n, d). Saving needs a registered probmp model.
    target : array_like (d,), optional
        ξ*; by default the base's: ``base.attractor()`` for a :class:`ds.base.DynamicalSystem`,
        else ``base.target_``.
    kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau : float
        Parameters of the stabilizing command (:class:`ds.stabilizer.Stabilized`).
    lwpr_params : dict, optional
        Keyword arguments of :class:`probmp.regression.lwpr.LWPR` for every correction
        (its dimensions come from the data, d in and out). Default
        ``{"init_D": 25, "w_gen": 0.2, "init_alpha": 100, "diag_only": True}``; use
        ``norm_in`` to express ``init_D`` in the units of ξ.
    fade_activation : float or None
        Locality of the corrections. LWPR's prediction is a normalised weighted mean of its
        local models, so it does not vanish away from the data (the nearest receptive
        field's linear model extrapolates). The correction is therefore multiplied by
        smoothstep((w_max − a/4) / (3a/4)), a = ``fade_activation`` and w_max the largest
        receptive-field activation at ξ: l = 0 where no RF is active above a/4 (far from
        where the teacher intervened), the LWPR prediction where one is active above a.
        None uses LWPR's prediction unchanged.
    lyapunov : None or fitted Lyapunov function with ``gradient(X)``, e.g. :class:`ds.clf.WSAQF`
        The V that the stabilizing command makes decrease (:mod:`ds.stabilizer`, "Any Lyapunov
        function"): None is the report's V = ½‖ξ − ξ*‖²; a learned V (fitted to the base's
        demonstrations, its target ξ*) lets the corrected field move away from the target in
        the Euclidean sense where the demonstrations do, and V̇ = ∇VᵀF < 0 still holds for
        every ξ ≠ ξ* whatever the corrections are.
    rate : float
        λ ≥ 0 (1/s), the rate term of :func:`ds.stabilizer.stabilizing_command`: V̇ ≤
        −λ‖∇V‖‖ξ − ξ*‖ everywhere, hence V(t) ≤ V(0) e^{−2λt} for V = ½‖ξ − ξ*‖² and for a
        WSAQF (ξᵀ∇V ≥ 2V, :mod:`ds.clf`), whatever the corrections are. 0 (the default) is the
        report's command, whose guaranteed inward speed κ_ξ exp(−σ_ξ‖ξ − ξ*‖) is slow far out.

    Attributes
    ----------
    correction_models_ : dict of str -> LWPR
        The trained corrections by context, in the order they were first trained (set by
        the first ``fit``/``partial_fit``).
    corrections : list of str
        Names of the trained corrections ([] before any training).
    """

    rollout_method = "euler"

    def __init__(self, base, target=None, kappa_xi=0.1, kappa_xidot=0.1, sigma_xi=1.0, sigma_xidot=1.0,
                 tau=10.0, lwpr_params=None, fade_activation=0.2, lyapunov=None, rate=0.0):
        self.base = base
        self.target = target
        self.kappa_xi = kappa_xi
        self.kappa_xidot = kappa_xidot
        self.sigma_xi = sigma_xi
        self.sigma_xidot = sigma_xidot
        self.tau = tau
        self.lwpr_params = lwpr_params
        self.fade_activation = fade_activation
        self.lyapunov = lyapunov
        self.rate = rate

    # ------------------------------------------------------------- parameters
    def attractor(self) -> np.ndarray:
        """ξ*: ``target``, or ``base.target_`` when ``target`` is None; shape (d,)."""
        target = self.target
        if target is None:
            # a DS base gives its attractor (NotFittedError while it is not fitted)
            target = self.base.attractor() if isinstance(self.base, DynamicalSystem) else \
                getattr(self.base, "target_", None)
            if target is None:
                raise ValueError("target must be given when base has no target_ attribute")
        return check_array(target, "target", ndim=1)

    @property
    def n_dims(self):
        """d, the dimension of the target."""
        return self.attractor().shape[0]

    def correction_params(self) -> dict:
        """The validated keyword arguments of every correction's :class:`LWPR`.

        Raises
        ------
        ValueError
            If ``lwpr_params`` sets ``n_in`` or ``n_out`` (the dimension of the DS).
        """
        params = dict(_DEFAULT_LWPR if self.lwpr_params is None else self.lwpr_params)
        for key in ("n_in", "n_out"):
            if key in params:
                raise ValueError(f"lwpr_params must not set {key}: it is the dimension of the DS")
        return params

    @property
    def corrections(self):
        return list(getattr(self, "correction_models_", {}))

    def correction_model(self, context="default"):
        """The LWPR model l of ``context``."""
        self._check_context(context, must_exist=True)
        return self.correction_models_[context]

    def _check_context(self, context, must_exist):
        if not isinstance(context, str) or not context:
            raise TypeError(f"context must be a non-empty string, got {context!r}")
        if must_exist and context not in self.corrections:
            raise ValueError(f"context {context!r} has no correction; known: {sorted(self.corrections)}")

    def _check_X(self, X, name):
        return check_points(X, self.n_dims, name)

    # ---------------------------------------------------------------- training
    def fit(self, X, Xdot, context="default"):
        """Train the correction of ``context`` afresh on imposed velocities, in the order given.

        An earlier correction of ``context`` is discarded; the other contexts are kept.

        Parameters
        ----------
        X : array_like (n, d) or (d,)
            Positions where the teacher imposed a velocity.
        Xdot : array_like, same shape as X
            The imposed velocities; l learns Xdot − g(X).
        context : str

        Returns
        -------
        self
        """
        return self._train(X, Xdot, context, afresh=True)

    def partial_fit(self, X, Xdot, context="default"):
        """Continue training the correction of ``context`` (created at the first call).

        Parameters
        ----------
        X : array_like (n, d) or (d,)
            One position or rows, used in order.
        Xdot : array_like, same shape as X
            The imposed velocities; l learns Xdot − g(X).
        context : str

        Returns
        -------
        self
        """
        return self._train(X, Xdot, context, afresh=False)

    def _train(self, X, Xdot, context, afresh):
        self._check_context(context, must_exist=False)
        params = self.correction_params()
        check_stabilizer_params(self.kappa_xi, self.kappa_xidot, self.sigma_xi, self.sigma_xidot, self.tau)
        if self.fade_activation is not None:
            check_positive(self.fade_activation, "fade_activation")
        check_positive(self.rate, "rate", strict=False)
        X = self._check_X(X, "X")
        V = check_array(Xdot, "Xdot")
        if V.ndim == 1:
            V = V[None]
        if V.shape != X.shape:
            raise ValueError(f"Xdot must have shape {X.shape} like X, got {np.shape(Xdot)}")
        models = getattr(self, "correction_models_", {})
        model = models.get(context)
        if afresh or model is None:
            model = LWPR(**params)
        model.partial_fit(X, V - self.base_velocity(X))
        models[context] = model
        self.correction_models_ = models
        return self

    def remove_correction(self, context):
        """Forget the correction of ``context``; returns self."""
        self._check_context(context, must_exist=True)
        del self.correction_models_[context]
        return self

    # --------------------------------------------------------------- the field
    def base_velocity(self, X):
        """g(ξ), X (n, d) -> (n, d)."""
        X = self._check_X(X, "X")
        return evaluate_field(as_field(self.base, "base"), X, "base")

    def correction(self, X, context="default"):
        """l(ξ) of ``context`` (zeros for a context without data), X (n, d) -> (n, d).

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before the first ``fit``/``partial_fit``.
        """
        X = self._check_X(X, "X")
        return self._correction_field(context)(X)

    def _correction_field(self, context):
        """l of ``context`` as a callable on validated rows (the checks done once, here)."""
        self._check_context(context, must_exist=False)
        if not hasattr(self, "correction_models_"):
            raise NotFittedError("this IncrementalDS has no trained correction yet: call fit or partial_fit "
                                 "first (context=None gives the base behaviour)")
        model = self.correction_models_.get(context)
        if model is None:
            return np.zeros_like
        if self.fade_activation is None:
            return model.predict
        a = check_positive(self.fade_activation, "fade_activation")

        def faded(X):
            L, w = model.predict(X, return_max_activation=True)
            u = np.clip((w - 0.25 * a) / (0.75 * a), 0.0, 1.0)
            return L * (u * u * (3.0 - 2.0 * u))

        return faded

    def _unstabilized_field(self, context, use_correction):
        """f = g + l as a callable on validated rows."""
        g = as_field(self.base, "base")
        corrected = use_correction and context is not None
        l_field = self._correction_field(context) if corrected else None

        def field(X):
            f = evaluate_field(g, X, "base")
            return f + l_field(X) if corrected else f

        return field

    def unstabilized(self, X, context="default", use_correction=True):
        """f = g + l (without the command u), X (n, d) -> (n, d)."""
        X = self._check_X(X, "X")
        return self._unstabilized_field(context, use_correction)(X)

    def _field(self, context="default", use_correction=True, xi_dot=None):
        """ξ̇ of Eq. 8 as a callable on validated rows, every parameter checked once (the
        rollout's field; :meth:`predict` evaluates it)."""
        target = self.attractor()
        params = check_stabilizer_params(self.kappa_xi, self.kappa_xidot, self.sigma_xi, self.sigma_xidot,
                                         self.tau)
        f_field = self._unstabilized_field(context, use_correction)
        grad = check_lyapunov(self.lyapunov)
        rate = check_positive(self.rate, "rate", strict=False)

        def field(X):
            f = f_field(X)
            u, _ = stabilizing_command(X, f, target, **params, xi_dot=xi_dot,
                                       gradient=None if grad is None else grad(X), rate=rate)
            return f + u

        return field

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
        return self._field(context, use_correction, xi_dot)(X)

    __call__ = predict

    def lyapunov_derivative(self, X, context="default", use_correction=True):
        """V̇ = ∇V(ξ)ᵀ ξ̇, shape (n,): ∇V = ξ − ξ* for V = ½‖ξ − ξ*‖² (``lyapunov`` None), else
        ``lyapunov.gradient``."""
        X = self._check_X(X, "X")
        grad = check_lyapunov(self.lyapunov)
        g = X - self.attractor() if grad is None else np.asarray(grad(X), dtype=float)
        return np.einsum("ij,ij->i", g, self._field(context, use_correction)(X))

    # ----------------------------------------------------------------- model io
    def to_state(self):
        base_entry, arrays = _io.pack(self.base, "base")
        lwpr = None if self.lwpr_params is None else {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.lwpr_params.items()}
        params = {"kappa_xi": self.kappa_xi, "kappa_xidot": self.kappa_xidot, "sigma_xi": self.sigma_xi,
                  "sigma_xidot": self.sigma_xidot, "tau": self.tau, "lwpr_params": lwpr, "base": base_entry,
                  "fade_activation": self.fade_activation, "rate": float(self.rate),
                  "target_from_base": self.target is None,
                  "fitted": hasattr(self, "correction_models_"), "contexts": []}
        arrays["target"] = self.attractor()
        if self.lyapunov is not None:
            entry, arr = _io.pack(self.lyapunov, "lyapunov")
            params["lyapunov"] = entry
            arrays.update(arr)
        for i, (name, model) in enumerate(getattr(self, "correction_models_", {}).items()):
            entry, arr = _io.pack(model, f"ctx{i}")
            params["contexts"].append({"name": name, "model": entry})
            arrays.update(arr)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        base = _io.unpack(params["base"], arrays, "base")
        lwpr = params["lwpr_params"]
        if lwpr is not None:
            lwpr = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in lwpr.items()}
        target = None if params.get("target_from_base", False) else arrays["target"]
        model = cls(base, target=target, kappa_xi=params["kappa_xi"], kappa_xidot=params["kappa_xidot"],
                    sigma_xi=params["sigma_xi"], sigma_xidot=params["sigma_xidot"], tau=params["tau"],
                    lwpr_params=lwpr, fade_activation=params["fade_activation"], rate=params.get("rate", 0.0),
                    lyapunov=_io.unpack(params["lyapunov"], arrays, "lyapunov") if params.get("lyapunov") else None)
        # files of the previous layout (no "fitted" entry) predicted with any context: fitted
        if params.get("fitted", True):
            model.correction_models_ = {ctx["name"]: _io.unpack(ctx["model"], arrays, f"ctx{i}")
                                        for i, ctx in enumerate(params["contexts"])}
        return model
