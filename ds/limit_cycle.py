"""A stable limit-cycle dynamical system learned from periodic demonstrations.

The periodic movement primitive of the bi-manual skills (:mod:`robots.bimanual`). Its form is a
*morphed phase oscillator* (Ajallooeian, van den Kieboom, Mukovskiy, Giese & Ijspeert, "A
general family of morphed nonlinear phase oscillators with arbitrary limit cycle shape",
Physica D 263, 2013): the demonstrated closed curve is written in polar coordinates of its own
plane, and the state is driven onto it by a contraction that is exact in those coordinates.

Coordinates. ``fit`` centres the data at c (the mean of the samples), takes the plane of the two
principal directions e₁, e₂ (oriented so that the demonstrations turn positively) and the
remaining directions e₃, …, e_d as normal coordinates:

    x = c + ρ (cos φ e₁ + sin φ e₂) + Σ_j w_j e_{j+2}.

Learned shape and speed (least squares on Fourier features of order M = ``n_harmonics``, with a
small ridge): the radius ρ*(φ), the normal offsets w*_j(φ) and the phase velocity Ω(φ) of the
demonstrations, each a truncated Fourier series in φ. Samples near the centre (ρ below
``min_radius`` times the median radius: the lead-in from rest) and samples turning backwards do
not enter the fits. Ω is floored at a fifth of its mean, ρ* at a fifth of its median (so the
cycle never passes through its own centre).

Dynamics (``gain`` = γ > 0):

    φ̇ = Ω(φ),
    ρ̇ = ρ*'(φ) Ω(φ) − γ (ρ − ρ*(φ)),
    ẇ_j = w*_j'(φ) Ω(φ) − γ (w_j − w*_j(φ)).

Stability: along a solution, e_ρ = ρ − ρ*(φ) and e_w = w − w*(φ) obey ė = −γ e exactly, so
e(t) = e^{−γt} e(0): every solution that starts off the centre axis (ρ > 0) converges to the
cycle exponentially at the rate γ, and ρ(t) = ρ*(φ(t)) + e^{−γt}(ρ(0) − ρ*(φ(0))) stays
positive (a convex combination of positive numbers). The centre axis ρ = 0 is the only set
that does not converge (φ is not defined there; ``predict`` uses φ = 0). The tests check the
rate by rollouts from random starts.

The DS protocol asks for a point :meth:`LimitCycleDS.attractor`; for a limit cycle it returns
the centre c, which is not attracting: the attracting set is the cycle (:meth:`cycle`), and
:meth:`distance_to_cycle` measures the distance to it (the norm of (e_ρ, e_w)).
"""

from __future__ import annotations

import numpy as np

from ds.base import DynamicalSystem
from probmp.io import register
from probmp.validation import check_array, check_fitted, check_int, check_positive

__all__ = ["LimitCycleDS"]

_RIDGE = 1e-8        # relative ridge of the Fourier least squares
_FLOOR = 0.2         # floors of Ω (fraction of its mean) and ρ* (fraction of the median radius)


def fourier_features(phi, n_harmonics: int):
    """Fourier features [1, cos φ, sin φ, …, cos Mφ, sin Mφ] and their derivatives in φ.

    Parameters
    ----------
    phi : ndarray (n,)
    n_harmonics : int
        M >= 0.

    Returns
    -------
    F, dF : ndarray (n, 2M + 1) each
    """
    k = np.arange(1, n_harmonics + 1)
    kp = np.multiply.outer(phi, k)
    c, s = np.cos(kp), np.sin(kp)
    F = np.concatenate([np.ones((len(phi), 1)), np.stack([c, s], axis=2).reshape(len(phi), -1)], axis=1)
    dF = np.concatenate([np.zeros((len(phi), 1)), np.stack([-s * k, c * k], axis=2).reshape(len(phi), -1)], axis=1)
    return F, dF


def _lstsq(F, y):
    G = F.T @ F
    G[np.diag_indices_from(G)] += _RIDGE * max(np.trace(G) / len(G), 1e-300)
    return np.linalg.solve(G, F.T @ y)


@register
class LimitCycleDS(DynamicalSystem):
    """Stable limit cycle x* (φ) learned from periodic demonstrations (a morphed phase oscillator).

    Parameters
    ----------
    n_harmonics : int
        Order M of the Fourier series of the shape and of the phase velocity.
    gain : float
        Contraction rate γ [1/s] towards the cycle.
    min_radius : float
        Samples with a radius below this fraction of the median radius are left out of the fits.

    Attributes
    ----------
    center_ : ndarray (d,)
        Centre c.
    basis_ : ndarray (d, d)
        Columns e₁ … e_d (e₁, e₂ span the cycle's plane).
    radius_coef_ : ndarray (2M + 1,)
        Fourier coefficients of ρ*(φ).
    normal_coef_ : ndarray (2M + 1, d − 2)
        Fourier coefficients of w*(φ).
    omega_coef_ : ndarray (2M + 1,)
        Fourier coefficients of Ω(φ) [rad/s].
    omega_floor_, radius_floor_ : float
        Floors of Ω and ρ*.
    period_ : float
        Mean period 2π / mean Ω [s].
    n_features_in_ : int
        d.
    """

    rollout_method = "rk4"

    def __init__(self, n_harmonics=4, gain=4.0, min_radius=0.3):
        self.n_harmonics = n_harmonics
        self.gain = gain
        self.min_radius = min_radius

    def _check_params(self):
        check_int(self.n_harmonics, "n_harmonics", minimum=0, maximum=50)
        check_positive(self.gain, "gain")
        if not (isinstance(self.min_radius, (int, float, np.floating)) and not isinstance(self.min_radius, bool)
                and 0.0 <= float(self.min_radius) < 1.0):
            raise ValueError(f"min_radius must be a number in [0, 1), got {self.min_radius!r}")

    def _check_fitted(self):
        if getattr(self, "radius_coef_", None) is None:
            check_fitted(self, "radius_coef_")

    # ------------------------------------------------------------------ fit
    def fit(self, X, Xdot) -> "LimitCycleDS":
        """Learn the cycle's plane, shape and phase velocity from samples of periodic motion.

        Parameters
        ----------
        X : array_like (n, d)
            Positions, d >= 2, n >= 4M + 3 samples (of one or several demonstrations).
        Xdot : array_like (n, d)
            Their velocities.

        Returns
        -------
        self
        """
        self._check_params()
        X = check_array(X, "X", ndim=2)
        Xdot = check_array(Xdot, "Xdot", ndim=2)
        n, d = X.shape
        if d < 2:
            raise ValueError(f"X must have at least 2 columns (a planar cycle), got shape {X.shape}")
        if Xdot.shape != X.shape:
            raise ValueError(f"Xdot must have the shape of X {X.shape}, got {Xdot.shape}")
        M = int(self.n_harmonics)
        if n < 4 * M + 3:
            raise ValueError(f"X must have at least {4 * M + 3} rows for n_harmonics={M}, got {n}")
        center = X.mean(axis=0)
        Z = X - center
        _, s, Vt = np.linalg.svd(Z, full_matrices=True)
        if s[1] <= 1e-12 * max(s[0], 1e-300):
            raise ValueError("X must span a plane (its samples lie on a line or a point)")
        basis = Vt.T.copy()
        u, v = Z @ basis[:, 0], Z @ basis[:, 1]
        ud, vd = Xdot @ basis[:, 0], Xdot @ basis[:, 1]
        rho2 = u * u + v * v
        turn = np.divide(u * vd - v * ud, rho2, out=np.zeros(n), where=rho2 > 0)
        if np.mean(turn) < 0:           # orient the plane so that the motion turns positively
            basis[:, 1] *= -1
            v, vd, turn = -v, -vd, -turn
        if d >= 3 and np.linalg.det(basis) < 0:
            basis[:, 2] *= -1
        phi = np.arctan2(v, u)
        rho = np.sqrt(rho2)
        keep = (rho >= float(self.min_radius) * np.median(rho)) & (turn > 0)
        if keep.sum() < 2 * M + 1:
            raise ValueError(f"X holds too few samples that turn about the centre ({int(keep.sum())}): "
                             "the demonstrations must be periodic")
        F, _ = fourier_features(phi[keep], M)
        self.center_ = center
        self.basis_ = basis
        self.radius_coef_ = _lstsq(F, rho[keep])
        self.normal_coef_ = _lstsq(F, (Z[keep] @ basis[:, 2:])).reshape(2 * M + 1, d - 2)
        self.omega_coef_ = _lstsq(F, turn[keep])
        mean_omega = float(np.mean(turn[keep]))
        self.omega_floor_ = _FLOOR * mean_omega
        self.radius_floor_ = _FLOOR * float(np.median(rho[keep]))
        self.period_ = 2 * np.pi / mean_omega
        self.n_features_in_ = d
        return self

    # ----------------------------------------------------------- evaluation
    def _shape(self, phi):
        """ρ*(φ), ρ*'(φ), w*(φ), w*'(φ), Ω(φ) at the phases phi (n,)."""
        F, dF = fourier_features(phi, int(self.n_harmonics))
        r, dr = F @ self.radius_coef_, dF @ self.radius_coef_
        low = r < self.radius_floor_
        r = np.where(low, self.radius_floor_, r)
        dr = np.where(low, 0.0, dr)
        return r, dr, F @ self.normal_coef_, dF @ self.normal_coef_, np.maximum(F @ self.omega_coef_,
                                                                                 self.omega_floor_)

    def _check_points(self, X, name="X"):
        self._check_fitted()
        X = check_array(X, name)
        d = self.n_features_in_
        if X.ndim == 1 and X.shape[0] == d:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != d:
            raise ValueError(f"{name} must have shape (n, {d}), got {np.shape(X)}")
        return X

    def _coordinates(self, X):
        Z = (X - self.center_) @ self.basis_
        return np.arctan2(Z[:, 1], Z[:, 0]), np.hypot(Z[:, 0], Z[:, 1]), Z[:, 2:]

    def phase(self, X) -> np.ndarray:
        """The phase φ ∈ (−π, π] of the points X (n, d) -> (n,)."""
        return self._coordinates(self._check_points(X))[0]

    def predict(self, X) -> np.ndarray:
        """Velocities at the rows of X.

        Parameters
        ----------
        X : array_like (n, d)

        Returns
        -------
        ndarray (n, d)
        """
        return self._velocity(self._check_points(X))

    def _velocity(self, X):
        phi, rho, w = self._coordinates(X)
        r, dr, ws, dws, om = self._shape(phi)
        g = float(self.gain)
        rho_dot = dr * om - g * (rho - r)
        w_dot = dws * om[:, None] - g * (w - ws)
        c, s = np.cos(phi), np.sin(phi)
        E = self.basis_
        V = (rho_dot * c - rho * om * s)[:, None] * E[:, 0] + (rho_dot * s + rho * om * c)[:, None] * E[:, 1]
        return V + w_dot @ E[:, 2:].T

    def _field(self):
        self._check_fitted()
        return self._velocity

    def attractor(self) -> np.ndarray:
        """The cycle's centre c (d,) — not attracting: the attracting set is :meth:`cycle`."""
        self._check_fitted()
        return self.center_.copy()

    def cycle(self, n_points: int = 200) -> np.ndarray:
        """Points of the limit cycle at ``n_points`` equally spaced phases, (n_points, d)."""
        self._check_fitted()
        n_points = check_int(n_points, "n_points", minimum=3, maximum=10_000_000)
        phi = np.linspace(-np.pi, np.pi, n_points, endpoint=False)
        r, _, ws, _, _ = self._shape(phi)
        E = self.basis_
        return self.center_ + (r * np.cos(phi))[:, None] * E[:, 0] + (r * np.sin(phi))[:, None] * E[:, 1] \
            + ws @ E[:, 2:].T

    def distance_to_cycle(self, X) -> np.ndarray:
        """‖(ρ − ρ*(φ), w − w*(φ))‖ of the points X (n, d) -> (n,), which decays as e^{−γt}."""
        phi, rho, w = self._coordinates(self._check_points(X))
        r, _, ws, _, _ = self._shape(phi)
        return np.sqrt((rho - r) ** 2 + np.sum((w - ws) ** 2, axis=1))

    # ------------------------------------------------------------ model files
    state_version = 1

    def to_state(self):
        self._check_fitted()
        params = {"n_harmonics": int(self.n_harmonics), "gain": float(self.gain),
                  "min_radius": float(self.min_radius), "omega_floor_": float(self.omega_floor_),
                  "radius_floor_": float(self.radius_floor_), "period_": float(self.period_)}
        arrays = {"center": self.center_, "basis": self.basis_, "radius_coef": self.radius_coef_,
                  "normal_coef": self.normal_coef_, "omega_coef": self.omega_coef_}
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(n_harmonics=params["n_harmonics"], gain=params["gain"], min_radius=params["min_radius"])
        model._check_params()
        M = int(model.n_harmonics)
        model.center_ = check_array(arrays["center"], "center", ndim=1)
        d = model.center_.shape[0]
        model.basis_ = check_array(arrays["basis"], "basis", shape=(d, d))
        model.radius_coef_ = check_array(arrays["radius_coef"], "radius_coef", shape=(2 * M + 1,))
        model.normal_coef_ = check_array(arrays["normal_coef"], "normal_coef", shape=(2 * M + 1, d - 2))
        model.omega_coef_ = check_array(arrays["omega_coef"], "omega_coef", shape=(2 * M + 1,))
        model.omega_floor_ = float(params["omega_floor_"])
        model.radius_floor_ = float(params["radius_floor_"])
        model.period_ = float(params["period_"])
        model.n_features_in_ = d
        return model
