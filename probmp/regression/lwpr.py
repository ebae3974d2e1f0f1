"""Locally Weighted Projection Regression (LWPR): the estimator.

An implementation of the incremental learner of Vijayakumar, D'Souza & Schaal,
"Incremental online learning in high dimensions", Neural Computation 17 (2005), with
the update rules, safety heuristics and defaults of the reference C library of Klanke &
Vijayakumar (``lwpr_init_model``, ``lwpr_aux_update_one``). Written from the paper and
the library's documented behaviour; no code of the library is used.

Each output dimension has its own set of receptive fields (RFs). RF ``r`` has a centre
c_r, a distance metric D_r = M_rᵀ M_r (M_r upper triangular, its Cholesky factor), the
activation w_r(x) = exp(−½ (x − c_r)ᵀ D_r (x − c_r)), and a local linear model fitted
by incremental partial least squares (PLS) with forgetting. An update with one sample
adapts the RFs active at it (means, PLS statistics, the distance metric by a gradient
step on a leave-one-out cost, optionally with meta-learned rates), adds PLS projections,
anneals the forgetting factors, and creates an RF at the sample where none is active
enough or prunes one of two RFs that overlap too much. The steps, in their order, are
described in :mod:`probmp.regression._lwpr_kernels` (the compiled kernels, the default
path) and written out with named fields in :mod:`probmp.regression.lwpr_reference`
(a readable numpy version that the tests compare the kernels against).

A prediction is the activation-weighted mean of the trustworthy RFs' local models with
activation above ``cutoff``; its confidence is the weighted predictive standard
deviation of the library (``lwpr_predict`` with ``conf``).

Inputs are divided by ``norm_in`` and outputs by ``norm_out`` before learning, as in the
library; choose them to give the inputs comparable ranges (the initial metric ``init_D``
refers to normalised inputs).

Model files (state version 2) store every RF field by name, one array per field and
output (``out0/c`` (R, n), ``out0/M`` (R, n, n), ...); version 1 (the packed rows of
the in-memory layout) is upgraded by :meth:`LWPR.upgrade_state`. The module holds the
estimator and both file layouts (version 1 frozen here), a little over 500 lines.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from sklearn.base import BaseEstimator

from probmp import io as _io
from probmp.regression._lwpr_kernels import (CREATE, FIELDS, GROUPS, PARAMS_KERNEL, PRUNE, field_offsets, input_moments,
                                             layout, new_row, predict_output, update_output, views)
from probmp.validation import MAX_STEPS, check_array, check_fitted, check_int, check_positive

__all__ = ["LWPR"]

logger = logging.getLogger(__name__)

# The fields of an RF and their shapes (n inputs; n PLS projections at most): the named
# arrays of a model file, one per field and output, each with a leading axis over the RFs.
# Projections j >= nreg are not in use (their statistics are zero, SSs2 and lam 1).
_FIELD_SHAPES = {name: shape for _, shape, names in GROUPS for name in names}
# the hyperparameters that may be arrays
_ARRAY_PARAMS = ("init_D", "init_alpha", "norm_in", "norm_out")
# fields that are integers or flags (stored as floats in the packed rows)
_INT_FIELDS = {"nreg": np.int64, "trust": np.bool_}

# The packed row layout of state version 1 (commit 84c22ba, ``ds.lwpr._layout``), frozen
# here so that old files stay readable whatever the in-memory layout becomes.
_V1_GROUPS = (
    ((), ("beta0", "sum_e2", "SSp", "trust", "nreg")),
    (("n",), ("c", "mean_x", "var_x")),
    (("n", "n"), ("M", "D", "alpha", "b", "hm")),
    (("p",), ("beta", "SSs2", "SSY", "sum_w", "H", "r", "sum_ecv2", "n_data", "lam", "s")),
    (("p", "n"), ("SXY", "SSX", "U", "P")),
)


def _v1_fields(rows, n):
    """Named fields of version-1 packed rows (R, n_state) for n inputs: {name: (R,) + shape}."""
    R = rows.shape[0]
    n_state = sum(len(names) * n ** len(shape) for shape, names in _V1_GROUPS)
    if rows.shape[1] != n_state:
        raise ValueError(f"LWPR state version 1: rows of {rows.shape[1]} numbers, expected {n_state} for {n} inputs")
    out, off = {}, 0
    for shape, names in _V1_GROUPS:
        shp = tuple(n for _ in shape)
        size = n ** len(shape)
        for name in names:
            out[name] = rows[:, off:off + size].reshape((R,) + shp).copy()
            off += size
    return out


@_io.register
class LWPR(BaseEstimator):
    """Locally Weighted Projection Regression (Vijayakumar, D'Souza & Schaal 2005).

    An online regressor: :meth:`partial_fit` learns from one sample or a batch of rows in
    order (the first call sets the input and output dimensions), :meth:`fit` starts afresh
    and makes ``n_epochs`` passes over the rows. The input and output dimensions come from
    the data (fitted attributes ``n_features_in_`` and ``n_outputs_``).

    Parameters (defaults of the reference C library ``lwpr_init_model``)
    ----------
    init_D : float, array (n_features,) or (n_features, n_features)
        Initial distance metric of new RFs (scalar: spherical, vector: diagonal), in
        normalised input units. Default 25.
    init_alpha : float or array (n_features, n_features)
        Initial learning rate(s) of the distance metric. Default 50.
    w_gen : float
        Create an RF when no activation exceeds it. Default 0.1.
    w_prune : float
        Prune one of two RFs whose activations both exceed it. Default 1.0.
    penalty : float
        Smoothness penalty γ on the size of D. Default 1e-6.
    meta : bool
        Meta-learn the learning rates of D (incremental delta-bar-delta). Default False.
    meta_rate : float
        Meta learning rate. Default 250.
    init_lambda, final_lambda, tau_lambda : float
        Forgetting factor: initial, final, and its annealing rate. Defaults 0.999,
        0.99999, 0.9999.
    add_threshold : float
        Add a PLS projection when the MSE ratio falls below it. Default 0.5.
    diag_only : bool
        Adapt only a diagonal distance metric. Default True.
    update_D : bool
        Adapt the distance metric at all. Default True.
    kernel : {"gaussian", "bisquare"}
        Activation profile. Default "gaussian".
    norm_in : array (n_features,), optional
        Input normalisation (inputs are divided by it). Default ones.
    norm_out : array (n_outputs,), optional
        Output normalisation. Default ones.
    cutoff : float
        Minimum activation of an RF contributing to a prediction. Default 0.001.
    guard_metric : bool
        Also skip (and halve the rate of) any metric step that would shrink a diagonal
        entry M_ii by more than 10% of itself. The library bounds a step by 10% of the
        largest entry of M only, so a small M_ii can be driven to ~0 in one step (after
        meta learning raised its rate); its gradient, proportional to M_ii, then vanishes
        and the RF stays unbounded along that axis for good. Default False (the
        library's rule).

    Attributes
    ----------
    n_features_in_ : int
        Input dimension, set by the first :meth:`fit` or :meth:`partial_fit`.
    n_outputs_ : int
        Output dimension, likewise.

    Parameters are validated when the model is set up (:meth:`fit`, or the first
    :meth:`partial_fit`); the flags ``diag_only``, ``kernel``, ``update_D`` and ``meta``
    are read at every update.
    """

    state_version = 2

    def __init__(self, init_D=25.0, init_alpha=50.0, w_gen=0.1, w_prune=1.0, penalty=1e-6, meta=False,
                 meta_rate=250.0, init_lambda=0.999, final_lambda=0.99999, tau_lambda=0.9999, add_threshold=0.5,
                 diag_only=True, update_D=True, kernel="gaussian", norm_in=None, norm_out=None, cutoff=0.001,
                 guard_metric=False):
        self.init_D = init_D
        self.init_alpha = init_alpha
        self.w_gen = w_gen
        self.w_prune = w_prune
        self.penalty = penalty
        self.meta = meta
        self.meta_rate = meta_rate
        self.init_lambda = init_lambda
        self.final_lambda = final_lambda
        self.tau_lambda = tau_lambda
        self.add_threshold = add_threshold
        self.diag_only = diag_only
        self.update_D = update_D
        self.kernel = kernel
        self.norm_in = norm_in
        self.norm_out = norm_out
        self.cutoff = cutoff
        self.guard_metric = guard_metric

    # ------------------------------------------------------------------ set-up
    def _setup(self, n_in, n_out):
        """Validate the parameters and allocate an empty model for n_in inputs, n_out outputs."""
        n = int(n_in)
        D = check_array(self.init_D, "init_D")
        if D.ndim == 0:
            D = np.eye(n) * check_positive(float(D), "init_D")
        elif D.shape == (n,):
            if np.any(D <= 0):
                raise ValueError("init_D must have positive diagonal entries")
            D = np.diag(D)
        elif D.shape != (n, n):
            raise ValueError(f"init_D must be a scalar, shape ({n},) or ({n}, {n}), got {D.shape}")
        try:
            M = np.linalg.cholesky(D).T
        except np.linalg.LinAlgError as exc:
            raise ValueError("init_D must be symmetric positive definite") from exc
        if not np.allclose(D, D.T):
            raise ValueError("init_D must be symmetric positive definite")
        if self.diag_only and np.any(D[~np.eye(n, dtype=bool)] != 0):
            raise ValueError("init_D must be diagonal when diag_only=True")
        alpha = check_array(self.init_alpha, "init_alpha")
        if alpha.ndim == 0:
            alpha = np.full((n, n), check_positive(float(alpha), "init_alpha"))
        elif alpha.shape != (n, n) or np.any(alpha <= 0):
            raise ValueError(f"init_alpha must be a positive scalar or ({n}, {n}) array")
        for name in ("w_gen", "w_prune", "meta_rate", "add_threshold", "cutoff"):
            check_positive(getattr(self, name), name)
        check_positive(self.penalty, "penalty", strict=False)
        for name in ("init_lambda", "final_lambda", "tau_lambda"):
            v = check_positive(getattr(self, name), name)
            if v > 1:
                raise ValueError(f"{name} must be in (0, 1], got {v!r}")
        if self.kernel not in ("gaussian", "bisquare"):
            raise ValueError(f"kernel must be 'gaussian' or 'bisquare', got {self.kernel!r}")
        norm_in = np.ones(n) if self.norm_in is None else check_array(
            self.norm_in, "norm_in", shape=(n,), positive=True)
        norm_out = np.ones(int(n_out)) if self.norm_out is None else check_array(
            self.norm_out, "norm_out", shape=(int(n_out),), positive=True)
        self._norm_in, self._norm_out = norm_in, norm_out
        self._unit_out = bool(np.all(self._norm_out == 1.0))
        self._init_D, self._init_M = D, M
        self._tri = (np.eye(n) if self.diag_only else np.triu(np.ones((n, n))))
        self._init_alpha = alpha * self._tri
        self._layout, self._n_state = layout(n)
        self._offs = field_offsets(self._layout)
        self._states = [np.zeros((16, self._n_state)) for _ in range(int(n_out))]
        self._n_rfs = [0] * int(n_out)
        self._n_pruned = [0] * int(n_out)
        self._n_data = 0
        self._mean_x = np.zeros(n)
        self._var_x = np.zeros(n)
        self._n, self._n_out = n, int(n_out)
        lam_f = self.final_lambda * (1.0 - self.tau_lambda)
        self._prm = np.array([lam_f if name == "lam_f" else float(getattr(self, name))
                              for name in PARAMS_KERNEL])
        self.n_features_in_ = n
        self.n_outputs_ = int(n_out)

    # ---------------------------------------------------------------- properties
    @property
    def n_receptive_fields(self):
        """Total number of receptive fields over all outputs (0 before any data)."""
        return int(sum(self._n_rfs)) if hasattr(self, "_n_rfs") else 0

    @property
    def n_receptive_fields_per_output(self):
        """Number of receptive fields of each output, list of ``n_outputs_`` ints ([] before any data)."""
        return list(self._n_rfs) if hasattr(self, "_n_rfs") else []

    @property
    def n_data(self):
        """Number of samples seen (0 before any data)."""
        return self._n_data if hasattr(self, "_n_data") else 0

    def receptive_fields(self, output=0):
        """Centres and distance metrics of the receptive fields of one output, in input units.

        Parameters
        ----------
        output : int
            Output index, 0 <= output < n_outputs_.

        Returns
        -------
        centres : ndarray, shape (R, n_features_in_)
        metrics : ndarray, shape (R, n_features_in_, n_features_in_)
        """
        check_fitted(self, "n_features_in_")
        output = check_int(output, "output", minimum=0, maximum=self._n_out - 1)
        v = views(self._states[output][: self._n_rfs[output]], self._layout)
        scale = self._norm_in
        return v["c"] * scale, v["D"] / np.outer(scale, scale)

    # ------------------------------------------------------------------ learning
    def _check_rows(self, X, Y, n_in=None, n_out=None):
        """X (n, n_in), Y (n, n_out) or (n,) (one output) as float arrays; n_in, n_out are
        checked where given."""
        X = check_array(X, "X", ndim=2, shape=(None, n_in) if n_in is not None else None)
        if X.shape[1] < 1:
            raise ValueError(f"X must have at least one column, got shape {X.shape}")
        Y = check_array(Y, "Y")
        if Y.ndim == 1 and n_out in (None, 1):
            Y = Y[:, None]
        if Y.ndim != 2 or Y.shape[0] != X.shape[0] or Y.shape[1] < 1 or (n_out is not None and Y.shape[1] != n_out):
            want = f"({X.shape[0]}, {'n_outputs' if n_out is None else n_out})"
            raise ValueError(f"Y must have shape {want} (or ({X.shape[0]},) for one output), got {Y.shape}")
        return X, Y

    def fit(self, X, Y, n_epochs=1):
        """Start afresh and learn from the rows of X, Y in order, ``n_epochs`` times.

        Parameters
        ----------
        X : array_like, shape (n, n_features)
        Y : array_like, shape (n, n_outputs), or (n,) for one output
        n_epochs : int
            Number of passes over the rows (>= 1; at most :data:`probmp.validation.MAX_STEPS`
            updates in all, ``n_epochs * n``).

        Returns
        -------
        self
        """
        n_epochs = check_int(n_epochs, "n_epochs", minimum=1, maximum=MAX_STEPS)
        X, Y = self._check_rows(X, Y)
        if n_epochs * X.shape[0] > MAX_STEPS:
            raise ValueError(f"n_epochs * n_samples must be <= {MAX_STEPS} updates, got n_epochs={n_epochs} "
                             f"with {X.shape[0]} samples")
        self._setup(X.shape[1], Y.shape[1])
        for _ in range(n_epochs):
            for i in range(X.shape[0]):
                self._update(X[i], Y[i])
        return self

    def partial_fit(self, X, Y):
        """Learn from one sample, or from the rows of X, Y in order.

        The first call sets the model up (``n_features_in_``, ``n_outputs_`` from the data);
        later calls continue learning and check the shapes.

        Parameters
        ----------
        X : array_like, shape (n_features,) for one sample, or (n, n_features)
        Y : array_like, shape (n_outputs,) (a scalar for one output) for one sample;
            (n, n_outputs), or (n,) for one output, for rows

        Returns
        -------
        self
        """
        try:  # (the per-sample path is kept lean: one update costs ~10 µs)
            xa = np.asarray(X, dtype=float)
        except (TypeError, ValueError):
            xa = check_array(X, "X")  # raises, naming X
        if xa.ndim != 1:
            if not hasattr(self, "_states"):
                X2, Y2 = self._check_rows(xa, Y)
                self._setup(X2.shape[1], Y2.shape[1])
            else:
                X2, Y2 = self._check_rows(xa, Y, self._n, self._n_out)
            for i in range(X2.shape[0]):
                self._update(X2[i], Y2[i])
            return self
        # one sample
        try:
            ya = np.asarray(Y, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            ya = check_array(Y, "Y")  # raises, naming Y
        if not hasattr(self, "_states"):
            if xa.shape[0] < 1 or ya.shape[0] < 1 or np.ndim(Y) > 2 or (np.ndim(Y) == 2 and np.shape(Y)[0] != 1):
                raise ValueError(f"X must have shape (n_features,) and Y (n_outputs,) for one sample, "
                                 f"got {xa.shape} and {np.shape(Y)}")
            if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
                check_array(xa, "X")
                check_array(ya, "Y")
            self._setup(xa.shape[0], ya.shape[0])
        if xa.shape != (self._n,) or not math.isfinite(sum(xa.tolist())):
            xa = check_array(xa, "X", shape=(self._n,))
        if ya.shape != (self._n_out,):
            raise ValueError(f"Y must have shape ({self._n_out},) for one sample, got {np.shape(Y)}")
        if not math.isfinite(sum(ya.tolist())):
            raise ValueError("Y contains NaN or inf")
        self._update(xa, ya)
        return self

    def _update(self, x, y):
        """One sample x (n_in,), y (n_out,), checked; returns the prediction at x made during
        the update, (n_out,) (before new RFs are added)."""
        xn = input_moments(self._mean_x, self._var_x, x, self._norm_in, self._n_data)
        self._n_data += 1
        yn = y if self._unit_out else y / self._norm_out
        # the flags are read at every update
        flags = (bool(self.diag_only), self.kernel == "bisquare", bool(self.update_D), bool(self.meta))
        out = np.zeros(self._n_out)
        for o in range(self._n_out):
            R = self._n_rfs[o]
            if R == 0:
                self._add_rf(o, xn, yn[o], -1)
                continue
            st = self._states[o]
            yp, action, index, n_red = update_output(st, R, self._offs, xn, yn[o], self._tri, *flags,
                                                             self._prm)
            out[o] = yp * self._norm_out[o]
            if n_red:
                logger.debug("LWPR: reduced %d distance-metric learning rate(s)", n_red)
            if action == CREATE:
                self._add_rf(o, xn, yn[o], index)
            elif action == PRUNE:
                st[index] = st[R - 1]
                self._n_rfs[o] = R - 1
                self._n_pruned[o] += 1
        return out

    def _add_rf(self, o, x, y, template):
        """Append an RF centred at x (normalised units), with the metric of RF ``template``
        of output o, or the initial metric where ``template`` is −1."""
        st = self._states[o]
        R = self._n_rfs[o]
        if R == st.shape[0]:
            st = np.concatenate([st, np.zeros_like(st)], axis=0)
            self._states[o] = st
        if template < 0:
            st[R] = new_row(self._layout, self._n_state, x, self._init_M, self._init_D, self._init_alpha, y,
                            2 if self._n > 1 else 1, self.init_lambda, self._tri)
        else:
            t = views(st[template:template + 1], self._layout)
            st[R] = new_row(self._layout, self._n_state, x, t["M"][0], t["D"][0], t["alpha"][0], t["beta0"][0],
                            int(t["nreg"][0]), self.init_lambda, self._tri)
        self._n_rfs[o] = R + 1

    # -------------------------------------------------------------- prediction
    def predict(self, X, return_std=False, return_max_activation=False):
        """Predict outputs (and confidence) at the rows of X.

        Parameters
        ----------
        X : array_like, shape (n, n_features_in_) (or (n_features_in_,) for one point)
        return_std : bool
            Also return the predictive standard deviation of the library's confidence
            bound (``inf`` where no trustworthy RF is active).
        return_max_activation : bool
            Also return the largest activation of any receptive field (the library's
            ``max_w``), a measure of how close X is to the training data.

        Returns
        -------
        Y : ndarray, shape (n, n_outputs_)
            0 where no trustworthy receptive field is active.
        std : ndarray, shape (n, n_outputs_), only with ``return_std``
        max_activation : ndarray, shape (n, n_outputs_), only with ``return_max_activation``
        """
        check_fitted(self, "n_features_in_")
        for name, flag in (("return_std", return_std), ("return_max_activation", return_max_activation)):
            if not isinstance(flag, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {flag!r}")
        X = check_array(X, "X")
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self._n:
            raise ValueError(f"X must have shape (n, {self._n}), got {X.shape}")
        Xn = X / self._norm_in
        N = X.shape[0]
        Y = np.zeros((N, self._n_out))
        S = np.full((N, self._n_out), np.inf)
        W = np.zeros((N, self._n_out))
        bisquare = self.kernel == "bisquare"
        for o in range(self._n_out):
            if self._n_rfs[o] == 0:
                continue
            y, sd, wmax = predict_output(self._states[o], self._n_rfs[o], self._offs, Xn, float(self.cutoff),
                                                 bisquare, bool(return_std))
            Y[:, o] = y * self._norm_out[o]
            W[:, o] = wmax
            if return_std:
                S[:, o] = sd * self._norm_out[o]
        out = (Y,) + ((S,) if return_std else ()) + ((W,) if return_max_activation else ())
        return out if len(out) > 1 else Y

    # ----------------------------------------------------------------- model io
    _PARAMS = ("w_gen", "w_prune", "penalty", "meta", "meta_rate", "init_lambda", "final_lambda", "tau_lambda",
               "add_threshold", "diag_only", "update_D", "kernel", "cutoff", "guard_metric")

    def to_state(self):
        """The fitted model as ``(params, arrays)`` (state version 2).

        ``params`` holds the hyperparameters as given (``init_D``, ``init_alpha``,
        ``norm_in``, ``norm_out`` there when None, a number or a list; when an array, in
        ``arrays`` as ``params/<name>``), ``n_features_in``, ``n_outputs``, ``n_data`` and
        ``n_pruned`` (per output); ``arrays`` the input moments ``mean_x``, ``var_x`` (n,),
        and every field of the R receptive fields of output o as ``out{o}/<field>`` of
        shape (R,) + the field's shape (``c`` (R, n), ``M`` (R, n, n), ``beta`` (R, n),
        ``U`` (R, n, n), ``nreg`` (R,) int, ``trust`` (R,) bool, ...).
        """
        check_fitted(self, "n_features_in_")
        params = {name: (v.item() if isinstance(v, np.generic) else v)
                  for name, v in ((name, getattr(self, name)) for name in self._PARAMS)}
        params["n_features_in"] = self._n
        params["n_outputs"] = self._n_out
        params["n_pruned"] = [int(c) for c in self._n_pruned]
        params["n_data"] = int(self._n_data)
        arrays = {"mean_x": self._mean_x.copy(), "var_x": self._var_x.copy()}
        for name in _ARRAY_PARAMS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                arrays[f"params/{name}"] = value.copy()
            elif isinstance(value, (list, tuple)):
                params[name] = np.asarray(value, dtype=float).tolist()
            else:  # None or a number
                params[name] = value.item() if isinstance(value, np.generic) else value
        for o in range(self._n_out):
            v = views(self._states[o][: self._n_rfs[o]], self._layout)
            for name in FIELDS:
                arrays[f"out{o}/{name}"] = v[name].astype(_INT_FIELDS.get(name, float))
        return params, arrays

    @classmethod
    def upgrade_state(cls, version, params, arrays):
        """Version 1 (packed rows ``rf{o}`` (R, n_state), ``n_in``/``n_out``; commit 84c22ba)
        -> version 2 (named fields ``out{o}/<field>``, ``n_features_in``/``n_outputs``)."""
        if version != 1:
            raise ValueError(f"LWPR state version {version!r} cannot be upgraded")
        params = dict(params)
        n = int(params.pop("n_in"))
        n_out = int(params.pop("n_out"))
        params["n_features_in"], params["n_outputs"] = n, n_out
        arrays = dict(arrays)
        for name in _ARRAY_PARAMS:  # version 1 stored them validated, as arrays
            arrays[f"params/{name}"] = arrays.pop(name)
        for o in range(n_out):
            rows = np.asarray(arrays.pop(f"rf{o}"), dtype=float)
            if rows.ndim != 2:
                raise ValueError(f"LWPR state version 1: rf{o} has shape {rows.shape}, expected (R, n_state)")
            for name, value in _v1_fields(rows, n).items():
                arrays[f"out{o}/{name}"] = value.astype(_INT_FIELDS.get(name, float))
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        """Rebuild a model from :meth:`to_state`'s ``(params, arrays)`` (state version 2)."""
        # files written before guard_metric existed used the library's rule
        kw = {name: params[name] for name in cls._PARAMS if name != "guard_metric"}
        kw["guard_metric"] = bool(params.get("guard_metric", False))
        for name in _ARRAY_PARAMS:
            kw[name] = np.array(arrays[f"params/{name}"]) if f"params/{name}" in arrays else params[name]
        model = cls(**kw)
        return cls._restore(model, params, arrays)

    def _restore(self, params, arrays):
        """Set up the model and fill it with the fitted state of :meth:`from_state`; returns self."""
        n, n_out = int(params["n_features_in"]), int(params["n_outputs"])
        self._setup(n, n_out)
        self._n_data = int(params["n_data"])
        self._n_pruned = [int(c) for c in params["n_pruned"]]
        self._mean_x = np.array(arrays["mean_x"], dtype=float)
        self._var_x = np.array(arrays["var_x"], dtype=float)
        for o in range(n_out):
            R = np.shape(arrays[f"out{o}/c"])[0]
            st = np.zeros((max(16, R), self._n_state))
            v = views(st[:R], self._layout)
            for name in FIELDS:
                key = f"out{o}/{name}"
                value = np.asarray(arrays[key])
                shape = (R,) + tuple(n for _ in _FIELD_SHAPES[name])
                if value.shape != shape:
                    raise ValueError(f"LWPR state {key} has shape {value.shape}, expected {shape}")
                v[name][...] = value
            self._states[o] = st
            self._n_rfs[o] = R
        return self
