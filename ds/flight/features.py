"""State layout of the flight models and the features their regressors learn.

State
-----
ξ is the pose of the point of interest (the grasp point): its position ``p`` and the
object's orientation as a unit quaternion ``q`` (object -> world, ``(w, x, y, z)``).
Orientation lives on SO(3), so its "derivative" in ξ̇ is the angular velocity ω in
the object frame (``q̇ = ½ q ⊗ (0, ω)``) and its "second derivative" in ξ̈ is ω̇. A
state vector is 13 numbers::

    x = (p (3), q (4), ṗ (3), ω (3))

Quaternions have no wrap-around (unlike Euler angles or rotation vectors, which
jump at ±π and a spinning hammer turns several times in flight), and the grasp
point's acceleration is a smooth function of (q, ṗ, ω): for a rigid body
``p̈ = c̈ + ω̇ × r + ω × (ω × r)`` (in the object frame) and ω̇ follows Euler's
equations — so ξ must hold the orientation and ξ̇ the angular velocity for a
learned model to predict the cycloid that a grasp point away from the centre of
mass traces. Gravity-only ballistics of the grasp point cannot.

Features
--------
The regressed part is expressed in the object frame, which makes it invariant to
translation (f never sees ``p``) and to the heading of the throw::

    inputs  u = (Rᵀ ṗ, ω)                 (6)
    outputs y = (Rᵀ (p̈ - g), ω̇)         (6)
    f(ξ, ξ̇) = (g + R y_p(u), y_ω(u))

with ``R = R(q / |q|)`` and the known gravity ``g`` (the same for every object; learning
it would only add error). Orientation-dependent drag, the centripetal and Euler
accelerations of the grasp point and Euler's equations are all functions of ``u``.

A learned regressor sees standardised inputs and outputs (:class:`FeatureScaling`), and
query inputs are clipped to the range of the standardised training inputs (regressors
extrapolate badly, and a filter must not run away with them); a physical law (ballistic,
drag) sees physical units, unclipped (:meth:`FeatureScaling.identity`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.rotations import quat_to_matrix, rotation_coefficients
from probmp.validation import check_array

__all__ = ["STATE_DIM", "P", "Q", "V", "W", "GRAVITY", "ROTATION_COEFFICIENTS", "FeatureScaling",
           "object_frame_inputs", "object_frame_targets"]

STATE_DIM = 13
#: Slices of a state vector: position, quaternion, velocity, angular velocity (object frame).
P, Q, V, W = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13)
#: Gravity, m/s² (world frame, z up).
GRAVITY = np.array([0.0, 0.0, -9.81])
#: ``B (4, 4, 3, 3)`` with ``R(q) = Σ_kj q_k q_j B_kj`` (:func:`probmp.rotations.rotation_coefficients`).
ROTATION_COEFFICIENTS = rotation_coefficients()


def object_frame_inputs(q, v, w, unit: bool = False, *, check: bool = True):
    """Object-frame inputs ``u = (Rᵀ ṗ, ω)`` (n, 6) and rotations ``R`` (n, 3, 3).

    Parameters
    ----------
    q : ndarray (n, 4)
        Quaternions (normalised here unless ``unit``).
    v : ndarray (n, 3)
        Grasp-point velocities (world frame).
    w : ndarray (n, 3)
        Angular velocities (object frame).
    unit : bool
        The quaternions are already unit.
    check : bool
        Check the arrays (finite, shapes (n, 4), (n, 3), (n, 3), no zero quaternion);
        ``False`` is the seam for the integrators' per-step calls, whose entry points
        checked the states.
    """
    if check:
        q = check_array(q, "q", ndim=2)
        n = len(q)
        if q.shape != (n, 4):
            raise ValueError(f"q must have shape (n, 4), got {q.shape}")
        v = check_array(v, "v", shape=(n, 3))
        w = check_array(w, "w", shape=(n, 3))
        if not np.all(np.max(np.abs(q), axis=1) > 0):
            raise ValueError("q holds a zero quaternion")
    R = quat_to_matrix(q if unit else q / np.sqrt(np.sum(q * q, axis=1, keepdims=True)), check=check)
    return np.concatenate([np.matmul(v[:, None, :], R)[:, 0], w], axis=1), R


def object_frame_targets(R, accelerations):
    """Regression targets ``y = (Rᵀ (p̈ - g), ω̇)`` (n, 6) of accelerations (n, 6) =
    (p̈ world, ω̇ object frame) at rotations R (n, 3, 3)."""
    R = check_array(R, "R", ndim=3)
    n = len(R)
    if R.shape != (n, 3, 3):
        raise ValueError(f"R must have shape (n, 3, 3), got {R.shape}")
    accelerations = check_array(accelerations, "accelerations", shape=(n, 6))
    return np.concatenate([np.einsum("nji,nj->ni", R, accelerations[:, :3] - GRAVITY), accelerations[:, 3:]], axis=1)


@dataclass(frozen=True, eq=False)
class FeatureScaling:
    """Standardisation of the regressor's inputs and outputs, and the input clipping range.

    The regressor sees ``clip((u - u_mean) / u_scale, u_low, u_high)`` and returns
    standardised outputs ``(y - y_mean) / y_scale``.

    Attributes
    ----------
    u_mean, u_scale, u_low, u_high, y_mean, y_scale : ndarray (6,)
    """

    u_mean: np.ndarray
    u_scale: np.ndarray
    u_low: np.ndarray
    u_high: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray

    FIELDS = ("u_mean", "u_scale", "u_low", "u_high", "y_mean", "y_scale")

    def __post_init__(self):
        # the means and scales finite (scales > 0), the clipping range may be infinite
        n = len(check_array(self.u_mean, "u_mean", ndim=1))
        for name in self.FIELDS:
            finite = name not in ("u_low", "u_high")
            arr = check_array(getattr(self, name), name, shape=(n,), finite=finite, positive=name.endswith("scale"))
            if not finite and np.isnan(arr).any():
                raise ValueError(f"{name} contains NaN")
            object.__setattr__(self, name, arr)
        if np.any(self.u_low > self.u_high):
            raise ValueError("u_low must be <= u_high")

    @classmethod
    def fit(cls, U, Y) -> "FeatureScaling":
        """Standardisation of training inputs U (n, 6) and outputs Y (n, 6); the clipping
        range is that of the standardised training inputs."""
        U = check_array(U, "U", ndim=2)
        Y = check_array(Y, "Y", shape=(len(U), None))
        u_mean, u_scale = U.mean(axis=0), U.std(axis=0) + 1e-9
        y_mean, y_scale = Y.mean(axis=0), Y.std(axis=0) + 1e-9
        Un = (U - u_mean) / u_scale
        return cls(u_mean, u_scale, Un.min(axis=0), Un.max(axis=0), y_mean, y_scale)

    @classmethod
    def identity(cls, n: int = 6) -> "FeatureScaling":
        """Physical units, no clipping (for physical laws)."""
        zero, one, inf = np.zeros(n), np.ones(n), np.full(n, np.inf)
        return cls(zero, one, -inf, inf, zero.copy(), one.copy())

    def inputs(self, U):
        """Standardised, clipped regressor inputs (n, 6) of object-frame inputs U (n, 6)."""
        return np.clip((U - self.u_mean) / self.u_scale, self.u_low, self.u_high)

    def standardize_outputs(self, Y):
        """Standardised regression targets (n, 6)."""
        return (Y - self.y_mean) / self.y_scale

    def outputs(self, Yn):
        """Object-frame outputs (n, 6) of standardised regressor outputs (n, 6)."""
        return Yn * self.y_scale + self.y_mean

    def packed(self) -> np.ndarray:
        """The constants of the compiled kernels (39,): u_mean, u_scale, u_low, u_high,
        y_mean, y_scale (6 each) and gravity (3) (see :mod:`ds.flight.linearization`)."""
        return np.concatenate([self.u_mean, self.u_scale, self.u_low, self.u_high,
                               self.y_mean, self.y_scale, GRAVITY]).astype(float)
