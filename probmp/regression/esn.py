"""Echo-state network: a leaky random reservoir with a ridge-regression readout.

The reservoir state ``h`` follows

    h_{t+1} = (1 - a) h_t + a tanh(W_in u_t + W h_t + b),

with ``W`` a sparse random matrix scaled to spectral radius ``rho < 1`` (the echo
state property), ``a`` the leak rate and ``u`` the (standardised) input. The
readout ``y = W_out [1, u, h]`` is fitted by ridge regression; nothing else is
trained.

Two modes:

* ``mode="sequence"`` (reservoir computing): each input sequence drives the
  reservoir from the zero state; the first ``washout`` states of each sequence are
  left out of the fit. ``predict`` returns one output per time step, and
  :meth:`EchoStateNetwork.step` / :meth:`EchoStateNetwork.readout` let a caller run
  the network in closed loop.
* ``mode="static"`` (a static regressor, used by :class:`ds.flight.FlightDynamics`):
  each sample's input is held for ``n_settle`` steps from the zero state and the
  final state is its feature vector — the reservoir as a random nonlinear feature
  map with a fading-memory settling transient. Vectorised over samples.

Static mode has two implementations of one recursion: :meth:`EchoStateNetwork.evaluate_static`,
batched numpy and the readable reference, and the compiled single-input kernel of
:mod:`probmp.regression._esn_kernels` behind :meth:`EchoStateNetwork.evaluate_static_one`
(the per-step path of filters); ``tests/test_esn.py`` checks that they agree.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from probmp import io
from probmp.validation import MAX_ELEMENTS, check_array, check_fitted, check_int, check_positive, check_random_state

from ._esn_kernels import row_stride, static_eval, static_output
from .readout import ridge_solve
from .static_reservoir import sparse_recurrent

__all__ = ["EchoStateNetwork"]


@io.register
class EchoStateNetwork(BaseEstimator):
    """Echo-state network regressor (leaky reservoir, ridge readout).

    Parameters
    ----------
    n_reservoir : int
        Number of reservoir units.
    spectral_radius : float
        Spectral radius of the recurrent matrix (``< 1`` for the echo state property).
    leak_rate : float
        Leak rate ``a`` in (0, 1].
    input_scaling : float
        Scale of the input weights (inputs are standardised first).
    bias_scaling : float
        Scale of the reservoir biases.
    density : float
        Fraction of non-zero recurrent weights.
    ridge : float
        Ridge penalty of the readout.
    mode : {"sequence", "static"}
    washout : int
        Sequence mode: initial states of each sequence left out of the fit.
    n_settle : int
        Static mode: steps the input is held for.
    random_state : None, int or Generator
    """

    def __init__(self, n_reservoir=200, spectral_radius=0.9, leak_rate=0.3, input_scaling=1.0,
                 bias_scaling=0.2, density=0.1, ridge=1e-6, mode="sequence", washout=10,
                 n_settle=8, random_state=None):
        self.n_reservoir = n_reservoir
        self.spectral_radius = spectral_radius
        self.leak_rate = leak_rate
        self.input_scaling = input_scaling
        self.bias_scaling = bias_scaling
        self.density = density
        self.ridge = ridge
        self.mode = mode
        self.washout = washout
        self.n_settle = n_settle
        self.random_state = random_state

    # ------------------------------------------------------------ validation
    def _check_params(self) -> None:
        # the recurrent matrix has n_reservoir² entries: at most MAX_ELEMENTS
        check_int(self.n_reservoir, "n_reservoir", minimum=1, maximum=int(MAX_ELEMENTS ** 0.5))
        check_positive(self.spectral_radius, "spectral_radius")
        leak = check_positive(self.leak_rate, "leak_rate")
        if leak > 1:
            raise ValueError(f"leak_rate must be in (0, 1], got {self.leak_rate!r}")
        check_positive(self.input_scaling, "input_scaling")
        check_positive(self.bias_scaling, "bias_scaling", strict=False)
        dens = check_positive(self.density, "density")
        if dens > 1:
            raise ValueError(f"density must be in (0, 1], got {self.density!r}")
        check_positive(self.ridge, "ridge", strict=False)
        if self.mode not in ("sequence", "static"):
            raise ValueError(f"mode must be 'sequence' or 'static', got {self.mode!r}")
        check_int(self.washout, "washout", minimum=0)
        check_int(self.n_settle, "n_settle", minimum=1)

    def _as_sequences(self, X, name, n_dims=None, min_rows=1):
        """List of 2-D float arrays; also whether the input was a single array."""
        if isinstance(X, (list, tuple)):
            if len(X) == 0:
                raise ValueError(f"{name} must not be empty")
            seqs = [check_array(x, f"{name}[{i}]", min_rows=min_rows) for i, x in enumerate(X)]
            single = False
        else:
            seqs = [check_array(X, name, min_rows=min_rows)]
            single = True
        out = []
        for i, s in enumerate(seqs):
            if s.ndim == 1:
                s = s[:, None]
            if s.ndim != 2:
                raise ValueError(f"{name} must be (n_samples, n_features) or a list of such arrays, got shape {s.shape}")
            if n_dims is not None and s.shape[1] != n_dims:
                raise ValueError(f"{name} has {s.shape[1]} feature(s), expected {n_dims}")
            out.append(s)
        return out, single

    # ------------------------------------------------------------- reservoir
    def _init_weights(self, n_in: int) -> None:
        rng = check_random_state(self.random_state)
        N = int(self.n_reservoir)
        self.W_in_ = self.input_scaling * rng.uniform(-1.0, 1.0, size=(n_in, N))
        self.W_ = sparse_recurrent(rng, N, self.density, self.spectral_radius)
        self.b_ = self.bias_scaling * rng.uniform(-1.0, 1.0, size=N)

    def _scale_in(self, X):
        return (X - self.x_mean_) / self.x_scale_

    def step(self, state, u):
        """One reservoir update for a batch.

        Parameters
        ----------
        state : ndarray (n, n_reservoir)
        u : ndarray (n, n_features)
            Inputs in the original (unstandardised) units.

        Returns
        -------
        ndarray (n, n_reservoir)
        """
        self._check_fitted()
        state, u = self._check_state_input(state, u)
        return self._step(state, self._scale_in(u) @ self.W_in_ + self.b_)

    def _check_state_input(self, state, u):
        """state (n, N) and u (n, n_features) (or 1-D single rows) as checked 2-D arrays."""
        N = self.W_.shape[0]
        state = np.atleast_2d(check_array(state, "state"))
        u = np.atleast_2d(check_array(u, "u"))
        if state.ndim != 2 or state.shape[1] != N:
            raise ValueError(f"state must have shape (n, {N}), got {np.shape(state)}")
        if u.ndim != 2 or u.shape[1] != self.n_features_in_:
            raise ValueError(f"u must have shape (n, {self.n_features_in_}), got {np.shape(u)}")
        if u.shape[0] != state.shape[0]:
            raise ValueError(f"u has {u.shape[0]} row(s), state has {state.shape[0]}")
        return state, u

    def _step(self, state, drive):
        a = self.leak_rate
        if a == 1.0:
            return np.tanh(drive + state @ self.W_)
        return (1.0 - a) * state + a * np.tanh(drive + state @ self.W_)

    def _run(self, U):
        """States (T, N) of one standardised sequence U (T, n_in) from zero."""
        drive = U @ self.W_in_ + self.b_
        H = np.empty((len(U), self.W_.shape[0]))
        h = np.zeros(self.W_.shape[0])
        for t in range(len(U)):
            h = self._step(h, drive[t])
            H[t] = h
        return H

    def _settle(self, U):
        """Static-mode states (n, N) of standardised inputs U (n, n_in)."""
        drive = U @ self.W_in_ + self.b_
        a = self.leak_rate
        h = np.tanh(drive)
        if a != 1.0:
            h *= a
        for _ in range(int(self.n_settle) - 1):
            h = self._step(h, drive)
        return h

    def _design(self, U, H):
        return np.hstack([np.ones((len(U), 1)), U, H])

    def transform(self, X):
        """Reservoir states.

        Parameters
        ----------
        X : array_like (n_samples, n_features) or list of such sequences

        Returns
        -------
        ndarray (n_samples, n_reservoir) or list of them
        """
        self._check_fitted()
        seqs, single = self._as_sequences(X, "X", n_dims=self.n_features_in_)
        out = [self._settle(self._scale_in(s)) if self.mode == "static" else self._run(self._scale_in(s)) for s in seqs]
        return out[0] if single else out

    def readout(self, state, u):
        """Outputs (n, n_outputs) of reservoir states (n, N) and inputs (n, n_features)."""
        self._check_fitted()
        state, u = self._check_state_input(state, u)
        U = self._scale_in(u)
        return self._design(U, state) @ self.W_out_ * self.y_scale_ + self.y_mean_

    # ----------------------------------------------------------- estimator
    def fit(self, X, Y):
        """Fit the ridge readout.

        Parameters
        ----------
        X : array_like (n_samples, n_features) or list of sequences (T_i, n_features)
        Y : array_like (n_samples, n_outputs) or (n_samples,), or list matching X

        Returns
        -------
        self
        """
        saved = dict(self.__dict__)
        try:
            return self._fit(X, Y)
        except BaseException:  # a failed fit changes nothing
            self.__dict__.clear()
            self.__dict__.update(saved)
            raise

    def _fit(self, X, Y):
        self._check_params()
        seqs, single = self._as_sequences(X, "X", min_rows=1)
        n_in = seqs[0].shape[1]
        seqs, _ = self._as_sequences(seqs, "X", n_dims=n_in)
        if single != (not isinstance(Y, (list, tuple))):
            raise ValueError("Y must be an array when X is an array, and a list of arrays when X is a list")
        targets, _ = self._as_sequences(Y, "Y")
        if len(targets) != len(seqs):
            raise ValueError(f"Y has {len(targets)} sequence(s), X has {len(seqs)}")
        for i, (s, t) in enumerate(zip(seqs, targets)):
            if len(s) != len(t):
                raise ValueError(f"Y[{i}] has {len(t)} samples, X[{i}] has {len(s)}")
            if t.shape[1] != targets[0].shape[1]:
                raise ValueError(f"Y[{i}] has {t.shape[1]} outputs, expected {targets[0].shape[1]}")
        self._y_1d = bool(np.ndim(Y) == 1) if single else bool(np.ndim(Y[0]) == 1)
        Xall = np.vstack(seqs)
        Yall = np.vstack(targets)
        self.n_features_in_ = n_in
        self.n_outputs_ = Yall.shape[1]
        self.x_mean_ = Xall.mean(axis=0)
        self.x_scale_ = np.where(Xall.std(axis=0) > 0, Xall.std(axis=0), 1.0)
        self.y_mean_ = Yall.mean(axis=0)
        self.y_scale_ = np.where(Yall.std(axis=0) > 0, Yall.std(axis=0), 1.0)
        self._init_weights(n_in)
        rows, outs = [], []
        for s, t in zip(seqs, targets):
            U = self._scale_in(s)
            if self.mode == "static":
                H = self._settle(U)
                keep = slice(None)
            else:
                H = self._run(U)
                keep = slice(min(int(self.washout), len(s) - 1), None)
            rows.append(self._design(U, H)[keep])
            outs.append(((t - self.y_mean_) / self.y_scale_)[keep])
        Phi = np.vstack(rows)
        T = np.vstack(outs)
        self.W_out_ = ridge_solve(Phi, T, self.ridge * len(Phi))
        return self

    def _check_fitted(self) -> None:
        check_fitted(self, "W_out_")

    def predict(self, X):
        """Outputs per sample (static mode) or per time step (sequence mode).

        Parameters
        ----------
        X : array_like (n_samples, n_features) or list of sequences

        Returns
        -------
        ndarray (n_samples, n_outputs) (or (n_samples,) if fitted on 1-D Y), or a list
        """
        self._check_fitted()
        seqs, single = self._as_sequences(X, "X", n_dims=self.n_features_in_)
        out = [self._predict_array(s) for s in seqs]
        return out[0] if single else out

    def _predict_array(self, X):
        """predict for one validated (n, n_features) float array (no checks; hot loops)."""
        if self.mode == "static":
            Y = self.evaluate_static(X)
        else:
            U = (X - self.x_mean_) / self.x_scale_
            H = self._run(U)
            Y = (H @ self.W_out_[1 + U.shape[1]:] + U @ self.W_out_[1:1 + U.shape[1]] + self.W_out_[0]) * self.y_scale_ + self.y_mean_
        return Y[:, 0] if self._y_1d else Y

    def _folded(self):
        """Static-mode constants with the input and output standardisation folded in
        (computed once per fitted model): ``drive = X A_in + c_in`` and
        ``Y = H A_h + X A_x + c_out`` in original units; last, the arguments of
        :func:`probmp.regression._esn_kernels.static_eval` (these constants and the CSC form of ``W``)."""
        folded = self.__dict__.get("_folded_cache")
        if folded is None or folded[0] is not self.W_out_:
            n_in = self.W_in_.shape[0]
            A_in = self.W_in_ / self.x_scale_[:, None]
            c_in = self.b_ - (self.x_mean_ / self.x_scale_) @ self.W_in_
            W_x, W_h = self.W_out_[1:1 + n_in], self.W_out_[1 + n_in:]
            A_h = W_h * self.y_scale_
            A_x = W_x / self.x_scale_[:, None] * self.y_scale_
            c_out = (self.W_out_[0] - (self.x_mean_ / self.x_scale_) @ W_x) * self.y_scale_ + self.y_mean_
            W = np.ascontiguousarray(self.W_)
            cols, rows = np.nonzero(W.T)  # column-major order: CSC of W for the single-input kernel
            indptr = np.searchsorted(cols, np.arange(W.shape[0] + 1)).astype(np.int64)
            stride = row_stride(n_in)
            one = (np.vstack([A_in, c_in, A_h.T]), np.vstack([A_x, c_out]), indptr,
                   (rows * stride).astype(np.uint64), W[rows, cols])
            folded = (self.W_out_, A_in, c_in, A_h, A_x, c_out, W, one)
            self._folded_cache = folded
        return folded

    def evaluate_static(self, X, jacobian=False):
        """Static-mode outputs (n, n_out) of inputs X (n, n_in) in original units, and
        with ``jacobian`` their Jacobians dY/dX (n, n_out, n_in) (no checks).

        The settling recursion ``h_1 = a tanh(d)``, ``h_{k+1} = (1-a) h_k + a tanh(d + h_k W)``
        (``d = X A_in + c_in``) is differentiated alongside:
        ``J_1 = a A_in diag(1 - t_1²)``, ``J_{k+1} = (1-a) J_k + a (A_in + J_k W) diag(1 - t_{k+1}²)``
        (row form, ``J_k = dh_k/dX``), and ``dY/dX = J A_h + A_x``.
        """
        _, A_in, c_in, A_h, A_x, c_out, W, _ = self._folded()
        a = self.leak_rate
        drive = X @ A_in
        drive += c_in
        t = np.tanh(drive)
        h = t if a == 1.0 else a * t
        if jacobian:
            J = A_in * (1.0 - t * t)[:, None, :]
            if a != 1.0:
                J *= a
        for _ in range(int(self.n_settle) - 1):
            pre = h @ W
            pre += drive
            t = np.tanh(pre)
            if jacobian:
                Jn = (A_in + J @ W) * (1.0 - t * t)[:, None, :]
                J = Jn if a == 1.0 else (1.0 - a) * J + a * Jn
            h = t if a == 1.0 else (1.0 - a) * h + a * t
        Y = h @ A_h
        Y += X @ A_x
        Y += c_out
        if not jacobian:
            return Y
        return Y, np.swapaxes(J @ A_h + A_x, 1, 2)

    def _static_one_args(self):
        """Arguments of :func:`probmp.regression._esn_kernels.static_eval` after the input: the folded constants
        (:meth:`_folded`), the recurrent matrix in CSC form, the leak rate and n_settle."""
        return self._folded()[7] + (float(self.leak_rate), int(self.n_settle))

    def evaluate_static_one(self, x, jacobian=True):
        """:meth:`evaluate_static` for one input x (n_in,) (float64, contiguous): ``y (n_out,)``
        and with ``jacobian`` also ``J (n_out, n_in)``, in one compiled call
        (:func:`probmp.regression._esn_kernels.static_eval`; per-step filtering and single-trajectory
        integration; no checks)."""
        y, J = static_eval(x, *self._static_one_args(), jacobian)
        return (y, J) if jacobian else y

    def static_kernel(self):
        """The compiled single-input static output for compiled callers: ``(f, args)`` with ``f(x, args)``
        a numba function returning ``y (n_out,)`` of one input ``x (n_in,)`` (float64, contiguous; no
        checks), the numbers of :meth:`evaluate_static_one` without the Jacobian.

        Returns
        -------
        f : numba dispatcher
        args : tuple
            The folded constants it takes (fixed while the network is fitted).
        """
        self._check_fitted()
        return static_output, self._static_one_args()

    def jacobian(self, X):
        """Static mode: outputs and their Jacobians with respect to the inputs.

        Parameters
        ----------
        X : array_like (n_samples, n_features)

        Returns
        -------
        Y : ndarray (n_samples, n_outputs)
        J : ndarray (n_samples, n_outputs, n_features)
            ``J[i, j, k] = ∂Y[i, j] / ∂X[i, k]`` (analytic).
        """
        self._check_fitted()
        if self.mode != "static":
            raise ValueError("jacobian is defined for mode='static' only (a sequence-mode output depends on the past)")
        seqs, single = self._as_sequences(X, "X", n_dims=self.n_features_in_)
        if not single:
            raise ValueError("X must be one (n_samples, n_features) array")
        return self.evaluate_static(seqs[0], jacobian=True)

    # ------------------------------------------------------------------- io
    _PARAMS = ("n_reservoir", "spectral_radius", "leak_rate", "input_scaling", "bias_scaling",
               "density", "ridge", "mode", "washout", "n_settle")

    def to_state(self):
        self._check_fitted()
        params = {k: getattr(self, k) for k in self._PARAMS}
        params = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in params.items()}
        params["y_1d"] = bool(self._y_1d)
        arrays = {k: getattr(self, k + "_") for k in ("W_in", "W", "b", "W_out", "x_mean", "x_scale", "y_mean", "y_scale")}
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        y_1d = bool(params.pop("y_1d"))
        model = cls(**params)
        model._check_params()
        for k in ("W_in", "W", "b", "W_out", "x_mean", "x_scale", "y_mean", "y_scale"):
            setattr(model, k + "_", check_array(arrays[k], k))
        N = int(model.n_reservoir)
        if model.W_.shape != (N, N) or model.W_in_.shape[1] != N:
            raise ValueError("model file: reservoir weights do not match n_reservoir")
        model.n_features_in_ = model.W_in_.shape[0]
        model.n_outputs_ = model.W_out_.shape[1]
        model._y_1d = y_1d
        return model
