"""Hand-pose features shared by the reachable and graspable spaces, and the base of their mixtures.

Pose representation
-------------------
A hand pose (position p, rotation R) enters the mixtures as the 9-vector

    z = (p, R e_x, R e_y)        (position, the first two columns of R)

— the "6D" rotation representation (Zhou et al., CVPR 2019). It is **continuous** and
**one-to-one** on SO(3) (the third column is R e_x × R e_y, so nothing is lost), unlike a
quaternion, whose two signs q and −q are the same rotation (a mixture on raw quaternions splits
every cluster of orientations between two antipodal copies, or meets a sign flip inside one
cluster), and unlike rotation vectors or Euler angles, which jump at ±π. Euclidean distance in
it is a smooth function of the rotation angle (‖ΔR e_x‖² + ‖ΔR e_y‖² ≤ ‖ΔR‖²_F = 4(1 − cos θ)
for a rotation by θ), and rotating the frame the pose is written in acts on it linearly:
with A = diag(R_o, R_o, R_o), z_world = A z_object + (p_o, 0, 0) — which makes the graspable
space of a flying object a mixture with closed-form transformed components
(:mod:`robots.catch_planner`). A point of R⁹ maps back to a pose by Gram–Schmidt
(:func:`features_to_poses`).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from probmp.gmm import GaussianMixture
from probmp.io import pack, unpack
from probmp.validation import check_array, check_fitted, check_int, check_random_state

__all__ = ["poses_to_features", "features_to_poses", "check_poses", "random_rotations"]


def check_poses(poses, name: str = "poses", tol: float = 1e-6) -> np.ndarray:
    """Validate homogeneous poses (n, 4, 4) (or one (4, 4)): finite, rotation blocks orthonormal.

    Parameters
    ----------
    poses : array_like (n, 4, 4) or (4, 4)
    name : str
        The argument's name in error messages.
    tol : float
        Largest |RᵀR − I| entry and |det R − 1| accepted.

    Returns
    -------
    ndarray (n, 4, 4)
    """
    P = check_array(poses, name)
    if P.ndim == 2:
        P = P[None]
    if P.ndim != 3 or P.shape[1:] != (4, 4) or len(P) == 0:
        raise ValueError(f"{name} must have shape (n, 4, 4) or (4, 4), got {np.shape(poses)}")
    R = P[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max()
    if err > tol or np.abs(np.linalg.det(R) - 1.0).max() > tol:
        raise ValueError(f"{name}: rotation blocks are not orthonormal (unit orientations required)")
    return P


def poses_to_features(poses) -> np.ndarray:
    """Hand poses (n, 4, 4) -> features (n, 9) = (p, R e_x, R e_y).

    Only shape and finiteness are checked (orthonormality is :func:`check_poses`'s job).

    Parameters
    ----------
    poses : ndarray (n, 4, 4)

    Returns
    -------
    ndarray (n, 9)
    """
    P = check_array(poses, "poses", shape=(None, 4, 4))
    return np.concatenate([P[:, :3, 3], P[:, :3, 0], P[:, :3, 1]], axis=1)


def features_to_poses(Z) -> np.ndarray:
    """Features (n, 9) -> poses (n, 4, 4), the rotation by Gram–Schmidt of (R e_x, R e_y).

    Parameters
    ----------
    Z : ndarray (n, 9)

    Returns
    -------
    ndarray (n, 4, 4)

    Raises
    ------
    ValueError
        If ``Z`` is not a finite (n, 9) array, or a row's two directions are zero or parallel.
    """
    Z = check_array(Z, "Z", shape=(None, 9))
    na = np.linalg.norm(Z[:, 3:6], axis=1, keepdims=True)
    if np.any(na == 0) or not np.all(np.isfinite(na)):
        raise ValueError("Z: the direction Z[:, 3:6] must be nonzero (and finite) in every row")
    a = Z[:, 3:6] / na
    b = Z[:, 6:9] - np.sum(a * Z[:, 6:9], axis=1, keepdims=True) * a
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    if np.any(nb == 0) or not np.all(np.isfinite(nb)):
        raise ValueError("Z: the directions Z[:, 3:6] and Z[:, 6:9] must not be parallel")
    b /= nb
    T = np.zeros((len(Z), 4, 4))
    T[:, :3, 0], T[:, :3, 1] = a, b
    T[:, 0, 2] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    T[:, 1, 2] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    T[:, 2, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    T[:, :3, 3] = Z[:, :3]
    T[:, 3, 3] = 1.0
    return T


def random_rotations(n: int, random_state=None) -> np.ndarray:
    """Rotation matrices uniform on SO(3) (normalised Gaussian quaternions).

    Parameters
    ----------
    n : int
    random_state : None, int or Generator

    Returns
    -------
    ndarray (n, 3, 3)
    """
    n = check_int(n, "n", minimum=0, maximum=10**8)
    rng = check_random_state(random_state)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


class PoseMixture(BaseEstimator):
    """Base of :class:`robots.reachable_space.ReachableSpace` and :class:`robots.graspable_space.GraspableSpace`:
    their shared fitting (held-out threshold), queries and model-file state on the pose features."""

    def split_holdout(self, n, rng):
        check_int(self.n_components, "n_components", minimum=1)
        if not 0.0 < self.holdout < 0.9:
            raise ValueError(f"holdout must be in (0, 0.9), got {self.holdout!r}")
        if not 0.5 <= self.keep < 1.0:
            raise ValueError(f"keep must be in [0.5, 1), got {self.keep!r}")
        perm = rng.permutation(n)
        n_hold = max(1, int(round(self.holdout * n)))
        return perm[n_hold:], perm[:n_hold]

    def fit_features(self, Z, rng, split=None):
        train_idx, hold_idx = self.split_holdout(len(Z), rng) if split is None else split
        hold, train = Z[hold_idx], Z[train_idx]
        if len(train) < self.n_components:
            raise ValueError(f"n_components={self.n_components} is larger than the training poses ({len(train)})")
        self.gmm_ = GaussianMixture(self.n_components, covariance_type=self.covariance_type,
                                    reg_covar=self.reg_covar, max_iter=self.max_iter,
                                    random_state=rng).fit(train)
        ll = self.gmm_.log_likelihood(hold)
        self.threshold_ = float(np.quantile(ll, 1.0 - self.keep))
        self.holdout_log_likelihood_ = float(ll.mean())
        self.n_train_ = int(len(train))
        return self

    def features(self, poses, name="poses"):
        check_fitted(self, "gmm_")
        return poses_to_features(check_poses(poses, name, tol=1e-4))

    def log_likelihood(self, poses) -> np.ndarray:
        """Log density of hand poses under the mixture (on the features z).

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,)
        """
        Z = self.features(poses)
        return self.gmm_.log_likelihood(Z)

    def contains(self, poses) -> np.ndarray:
        """Whether each pose's log density reaches :attr:`threshold_`.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,) of bool
        """
        return self.log_likelihood(poses) >= self.threshold_

    def mixture_state(self, extra):
        check_fitted(self, "gmm_")
        seed = self.random_state if isinstance(self.random_state, (int, type(None))) else None
        params = {k: getattr(self, k) for k in self.get_params(deep=False) if k != "random_state"}
        params["random_state"] = seed
        params |= {"threshold": self.threshold_, "holdout_log_likelihood": self.holdout_log_likelihood_,
                   "n_train": self.n_train_} | extra
        entry, arrays = pack(self.gmm_, "gmm")
        params["gmm"] = entry
        return params, arrays

    @classmethod
    def from_mixture_state(cls, params, arrays, names):
        params = dict(params)
        fitted = {k: params.pop(k) for k in ["threshold", "holdout_log_likelihood", "n_train"] + names}
        gmm = unpack(params.pop("gmm"), arrays, "gmm")
        if not isinstance(gmm, GaussianMixture) or gmm.n_features_in_ != 9:
            raise ValueError("model file: the mixture must be a GaussianMixture over the 9 pose features")
        model = cls(**params)
        model.gmm_ = gmm
        model.threshold_ = float(fitted.pop("threshold"))
        model.holdout_log_likelihood_ = float(fitted.pop("holdout_log_likelihood"))
        model.n_train_ = int(fitted.pop("n_train"))
        for k, v in fitted.items():
            setattr(model, k + "_", v)
        return model
