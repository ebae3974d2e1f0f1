"""Stereo pinhole cameras at the iCub's eyes, placed by the iCub's published eye kinematics.

icub-models' iCub has no eye frames, so the eyes are added here from the iCub's own head
kinematics: the eye chain ``iCubEye`` of robotology's iKin library (``icub-main``,
``src/libraries/iKin/src/iKinFwd.cpp``, ``iCubEye::allocate``, the branch of hardware versions
2.x other than 2.10; read at commit 24c1a00 of github.com/robotology/icub-main). The chain is
written again here in numpy (:data:`ICUB_EYE_DH`, :func:`eye_pose`): the fixed base transform
``H0`` from the iCub root frame, then eight standard Denavit–Hartenberg links
``T = Rz(θ + offset) · Tz(d) · Tx(a) · Rx(α)``:

====  ==============  =======  ========  =====  ========
link  joint           a [m]    d [m]     α      offset
====  ==============  =======  ========  =====  ========
0     torso pitch     0.032    0         π/2    0
1     torso roll      0        −0.0055   π/2    −π/2
2     torso yaw       0        −0.2233   −π/2   −π/2
3     neck pitch      0.0095   0         π/2    π/2
4     neck roll       0        0         −π/2   −π/2
5     neck yaw        −0.0509  0.08205   −π/2   π/2
6     eyes tilt       0        ±0.034    −π/2   0
7     eye pan         0        0         π/2    −π/2
====  ==============  =======  ========  =====  ========

(``d`` of link 6 is +0.034 for the right eye, −0.034 for the left.) As in iKin's gaze
controller (``iKinGazeCtrl``, ``controller.cpp``), the left eye's pan is version + vergence/2
and the right eye's version − vergence/2. The joint signs of iKin and of the URDF agree:
``tests/test_cameras.py`` checks that the neck-yaw frame of this chain keeps a constant
orientation in the URDF's ``head`` frame over random torso and neck configurations, and a
position constant within 1 cm (iKin's and icub-models' link lengths differ by millimetres: up
to 7 mm over the joint ranges).

The eye frame is a camera frame: z along the optical axis, x to the right of the image, y
down. A world point X in the eye frame ``(x, y, z)`` (z > 0 in front) projects to normalised
coordinates ``m = (x/z, y/z)``, which a radial lens distortion bends to
``m_d = m (1 + k1 r² + k2 r⁴)`` (``r = |m|``), and then to pixels ``i = fx m_d,x + cx`` (the
column) and ``j = fy m_d,y + cy`` (the row). A point is *in view* when it is in front of the
eye (z > :data:`NEAR_PLANE`) and its pixel lies inside the image, ``0 ≤ i < width``,
``0 ≤ j < height``.

The intrinsics are recorded in one place, :data:`ICUB_INTRINSICS`: the resolution 320 × 240
of the iCub's eye cameras and focal lengths close to the iCub's stereo calibration file
(``icub-main``, ``app/cameraCalibration/conf/icubEyes.ini``: fx ≈ 219–226 px), the principal
point at the image centre, and a *chosen* barrel distortion (k1 = −0.2, k2 = 0.05; milder than
the real lenses' k1 ≈ −0.38), the same for both eyes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from probmp.validation import check_array, check_float, check_random_state

__all__ = ["ICUB_EYE_DH", "ICUB_INTRINSICS", "NEAR_PLANE", "CameraIntrinsics", "eye_pose", "StereoEyes"]

#: (a [m], d [m], α [rad], offset [rad]) of the eight links of iKin's ``iCubEye`` (version 2.x);
#: link 6's ``d`` is given for the right eye (the left eye's is its negative).
ICUB_EYE_DH = (
    (0.032, 0.0, np.pi / 2, 0.0),
    (0.0, -0.0055, np.pi / 2, -np.pi / 2),
    (0.0, -0.2233, -np.pi / 2, -np.pi / 2),
    (0.0095, 0.0, np.pi / 2, np.pi / 2),
    (0.0, 0.0, -np.pi / 2, -np.pi / 2),
    (-0.0509, 0.08205, -np.pi / 2, np.pi / 2),
    (0.0, 0.034, -np.pi / 2, 0.0),
    (0.0, 0.0, np.pi / 2, -np.pi / 2),
)

#: iKin's base transform of the eye chain: root frame -> link-0 frame.
_H0 = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

#: Points closer than this to an eye's image plane along its optical axis are not in view [m].
NEAR_PLANE = 0.02


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics with a two-term radial distortion.

    Parameters
    ----------
    width, height : int
        Image size [px].
    fx, fy : float
        Focal lengths [px].
    cx, cy : float
        Principal point [px].
    k1, k2 : float
        Radial distortion coefficients (the module docstring gives the model).
    """

    width: int = 320
    height: int = 240
    fx: float = 225.0
    fy: float = 225.0
    cx: float = 160.0
    cy: float = 120.0
    k1: float = -0.2
    k2: float = 0.05

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
                raise ValueError(f"{name} must be an int >= 2, got {v!r}")
        for name in ("fx", "fy"):
            check_float(getattr(self, name), name, minimum=1e-9)
        for name in ("cx", "cy", "k1", "k2"):
            check_float(getattr(self, name), name)
        r2 = np.linspace(0.0, self.max_radius() ** 2, 200)
        if np.any(1 + 3 * self.k1 * r2 + 5 * self.k2 * r2 ** 2 <= 0):  # d(r (1 + k1 r² + k2 r⁴))/dr
            raise ValueError(f"k1, k2 = {self.k1}, {self.k2}: the distortion folds over inside the image")

    def max_radius(self) -> float:
        """1.5 × the normalised radius of the image's farthest corner: the radius up to which the
        distortion must be invertible (monotonic) [dimensionless]."""
        dx = max(self.cx, self.width - self.cx) / self.fx
        dy = max(self.cy, self.height - self.cy) / self.fy
        return float(np.hypot(dx, dy)) * 1.5

    def distort(self, m: np.ndarray) -> np.ndarray:
        """Normalised coordinates ``(n, 2)`` -> distorted normalised coordinates ``(n, 2)``."""
        r2 = np.sum(m * m, axis=-1, keepdims=True)
        return m * (1 + self.k1 * r2 + self.k2 * r2 * r2)

    def undistort(self, md: np.ndarray, n_iter: int = 20) -> np.ndarray:
        """Invert :meth:`distort` by fixed-point iteration (``(n, 2)`` -> ``(n, 2)``)."""
        m = md.copy()
        for _ in range(n_iter):
            r2 = np.sum(m * m, axis=-1, keepdims=True)
            m = md / (1 + self.k1 * r2 + self.k2 * r2 * r2)
        return m

    def to_pixels(self, m: np.ndarray) -> np.ndarray:
        """Normalised coordinates ``(n, 2)`` -> pixels ``(n, 2)`` (column i, row j), distortion included."""
        md = self.distort(m)
        return np.stack([self.fx * md[..., 0] + self.cx, self.fy * md[..., 1] + self.cy], axis=-1)

    def from_pixels(self, p: np.ndarray) -> np.ndarray:
        """Pixels ``(n, 2)`` -> undistorted normalised coordinates ``(n, 2)``."""
        md = np.stack([(p[..., 0] - self.cx) / self.fx, (p[..., 1] - self.cy) / self.fy], axis=-1)
        return self.undistort(md)

    def inside(self, p: np.ndarray) -> np.ndarray:
        """Whether pixels ``(n, 2)`` lie inside the image, ``(n,)`` bool."""
        return (p[..., 0] >= 0) & (p[..., 0] < self.width) & (p[..., 1] >= 0) & (p[..., 1] < self.height)


#: The eye cameras' intrinsics (both eyes), recorded once (see the module docstring).
ICUB_INTRINSICS = CameraIntrinsics()


def _dh(a, d, alpha, theta):
    c, s = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(np.shape(theta) + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = c, -s * ca, s * sa, a * c
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = s, c * ca, -c * sa, a * s
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def eye_pose(torso, neck, tilt=0.0, version=0.0, vergence=0.0, eye="left", n_links=8) -> np.ndarray:
    """Pose of an eye (camera frame) in the iCub's root frame, by iKin's ``iCubEye`` chain.

    Parameters
    ----------
    torso : array_like (3,) or (m, 3)
        Torso pitch, roll, yaw [rad] (the URDF's ``torso_pitch, torso_roll, torso_yaw``).
    neck : array_like (3,) or (m, 3)
        Neck pitch, roll, yaw [rad].
    tilt, version, vergence : float
        Eye angles [rad]; the pan of the left eye is ``version + vergence/2``, of the right
        ``version − vergence/2``.
    eye : {"left", "right"}
    n_links : int
        Links to chain (8: the eye; 6: the neck-yaw frame, for checks).

    Returns
    -------
    ndarray (4, 4) or (m, 4, 4)
    """
    if eye not in ("left", "right"):
        raise ValueError(f"eye must be 'left' or 'right', got {eye!r}")
    torso = check_array(torso, "torso")
    neck = check_array(neck, "neck")
    if torso.shape[-1:] != (3,) or torso.ndim > 2:
        raise ValueError(f"torso must have shape (3,) or (m, 3), got {torso.shape}")
    if neck.shape[-1:] != (3,) or neck.ndim > 2:
        raise ValueError(f"neck must have shape (3,) or (m, 3), got {neck.shape}")
    tilt = check_float(tilt, "tilt")
    version = check_float(version, "version")
    vergence = check_float(vergence, "vergence")
    single = torso.ndim == 1 and neck.ndim == 1
    torso, neck = np.atleast_2d(torso), np.atleast_2d(neck)
    torso, neck = np.broadcast_arrays(torso, neck)
    pan = version + vergence / 2 if eye == "left" else version - vergence / 2
    q = np.concatenate([torso, neck, np.full((len(torso), 1), tilt), np.full((len(torso), 1), pan)], axis=1)
    H = np.broadcast_to(_H0, (len(q), 4, 4)).copy()
    for k in range(n_links):
        a, d, alpha, offset = ICUB_EYE_DH[k]
        if k == 6 and eye == "left":
            d = -d
        H = H @ _dh(a, d, alpha, q[:, k] + offset)
    return H[0] if single else H


class StereoEyes:
    """The iCub's two eye cameras at a fixed head posture: projection, view check, triangulation.

    Parameters
    ----------
    torso, neck : array_like (3,)
        The fixed torso (pitch, roll, yaw) and neck (pitch, roll, yaw) angles [rad].
    tilt, version, vergence : float
        The fixed eye angles [rad] (module docstring).
    intrinsics : CameraIntrinsics or (CameraIntrinsics, CameraIntrinsics)
        Both eyes' intrinsics, or (left, right).

    Attributes
    ----------
    pose_left, pose_right : ndarray (4, 4)
        Camera frames in the root frame.
    intrinsics_left, intrinsics_right : CameraIntrinsics

    Notes
    -----
    Pixels are rows ``(i_L, j_L, i_R, j_R)`` (column and row in the left image, then in the
    right). :meth:`triangulate` uses this object's own geometry: to model a miscalibrated
    pipeline, project with the true eyes and triangulate with :meth:`perturbed` ones.
    """

    def __init__(self, torso=(0.0, 0.0, 0.0), neck=(-0.5, 0.0, 0.0), tilt=0.0, version=0.0,
                 vergence=np.deg2rad(10.0), intrinsics=ICUB_INTRINSICS):
        self.torso = check_array(torso, "torso", shape=(3,))
        self.neck = check_array(neck, "neck", shape=(3,))
        self.tilt, self.version, self.vergence = (check_float(tilt, "tilt"), check_float(version, "version"),
                                                  check_float(vergence, "vergence"))
        if isinstance(intrinsics, CameraIntrinsics):
            intrinsics = (intrinsics, intrinsics)
        if (not isinstance(intrinsics, (tuple, list)) or len(intrinsics) != 2
                or not all(isinstance(c, CameraIntrinsics) for c in intrinsics)):
            raise TypeError(f"intrinsics must be a CameraIntrinsics or a pair of them, got {intrinsics!r:.80}")
        self.intrinsics_left, self.intrinsics_right = intrinsics
        self.pose_left = eye_pose(self.torso, self.neck, self.tilt, self.version, self.vergence, "left")
        self.pose_right = eye_pose(self.torso, self.neck, self.tilt, self.version, self.vergence, "right")

    def perturbed(self, vergence_error=0.0, focal_scale=1.0) -> "StereoEyes":
        """The same eyes believed (or changed) to have another vergence and focal lengths.

        Parameters
        ----------
        vergence_error : float
            Added to the vergence [rad].
        focal_scale : float
            Factor on both eyes' fx and fy.

        Returns
        -------
        StereoEyes
        """
        vergence_error = check_float(vergence_error, "vergence_error")
        focal_scale = check_float(focal_scale, "focal_scale", minimum=1e-6)
        intr = tuple(replace(c, fx=c.fx * focal_scale, fy=c.fy * focal_scale)
                     for c in (self.intrinsics_left, self.intrinsics_right))
        return StereoEyes(self.torso, self.neck, self.tilt, self.version, self.vergence + vergence_error, intr)

    def _camera_coords(self, X):
        out = []
        for pose in (self.pose_left, self.pose_right):
            R, t = pose[:3, :3], pose[:3, 3]
            out.append((X - t) @ R)
        return out

    def project(self, X, noise=0.0, random_state=None):
        """Pixels of world points in both images and whether each is in both views.

        Parameters
        ----------
        X : array_like (n, 3)
            Points in the root frame [m].
        noise : float
            Deviation of Gaussian pixel noise [px], drawn independently per coordinate.
        random_state : None, int or Generator
            For the noise.

        Returns
        -------
        pixels : ndarray (n, 4)
            ``(i_L, j_L, i_R, j_R)``; rows of points behind an eye hold NaN.
        visible : ndarray (n,) bool
            In front of both eyes and inside both images (after the noise).
        """
        X = check_array(X, "X", ndim=2, shape=(None, 3))
        noise = check_float(noise, "noise", minimum=0.0)
        rng = check_random_state(random_state)
        pix, vis = [], np.ones(len(X), bool)
        for C, intr in zip(self._camera_coords(X), (self.intrinsics_left, self.intrinsics_right)):
            front = C[:, 2] > NEAR_PLANE
            z = np.where(front, C[:, 2], 1.0)
            m = C[:, :2] / z[:, None]
            # beyond the distortion's valid radius a point is far outside the image anyway
            big = np.linalg.norm(m, axis=1) > intr.max_radius()
            p = intr.to_pixels(np.where(big[:, None], np.nan, m))
            p[~front] = np.nan
            pix.append(p)
            vis &= front & ~big
        P = np.concatenate(pix, axis=1)
        if noise > 0:
            P = P + noise * rng.standard_normal(P.shape)
        with np.errstate(invalid="ignore"):
            vis &= self.intrinsics_left.inside(P[:, :2]) & self.intrinsics_right.inside(P[:, 2:])
        return P, vis

    def in_view(self, X) -> np.ndarray:
        """Whether world points ``(n, 3)`` are in view of both eyes, ``(n,)`` bool."""
        return self.project(X)[1]

    def check_pixels(self, pixels, name: str = "pixels") -> np.ndarray:
        """Validate stereo pixel rows: shape ``(n, 4)``, finite, inside both images.

        Parameters
        ----------
        pixels : array_like (n, 4)
        name : str
            The argument's name in the error.

        Returns
        -------
        ndarray (n, 4)

        Raises
        ------
        ValueError
            For a wrong shape, NaN or inf, or a pixel outside its image.
        """
        P = check_array(pixels, name, ndim=2, shape=(None, 4))
        inside = self.intrinsics_left.inside(P[:, :2]) & self.intrinsics_right.inside(P[:, 2:])
        if not np.all(inside):
            bad = np.flatnonzero(~inside)
            raise ValueError(f"{name}: {len(bad)} row(s) outside the {self.intrinsics_left.width}x"
                             f"{self.intrinsics_left.height} images (first: row {bad[0]}, {P[bad[0]]})")
        return P

    def rays(self, pixels):
        """World rays through stereo pixels: origins ``(2, 3)`` and unit directions ``(n, 2, 3)``.

        Parameters
        ----------
        pixels : array_like (n, 4)

        Returns
        -------
        origins : ndarray (2, 3)
            The left and the right eye's optical centres.
        directions : ndarray (n, 2, 3)
        """
        P = self.check_pixels(pixels)
        dirs = []
        for pose, intr, p in ((self.pose_left, self.intrinsics_left, P[:, :2]),
                              (self.pose_right, self.intrinsics_right, P[:, 2:])):
            m = intr.from_pixels(p)
            d = np.c_[m, np.ones(len(m))] @ pose[:3, :3].T
            dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        return np.stack([self.pose_left[:3, 3], self.pose_right[:3, 3]]), np.stack(dirs, axis=1)

    def triangulate(self, pixels) -> np.ndarray:
        """3-D points from stereo pixels by this geometry: the midpoint of the rays' common normal.

        Parameters
        ----------
        pixels : array_like (n, 4)

        Returns
        -------
        ndarray (n, 3)
            Points in the root frame [m] (NaN for parallel rays).
        """
        o, d = self.rays(pixels)
        d1, d2 = d[:, 0], d[:, 1]
        w = o[0] - o[1]
        a, b, c = (d1 * d1).sum(1), (d1 * d2).sum(1), (d2 * d2).sum(1)
        e, f = d1 @ w, d2 @ w
        den = a * c - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(den > 1e-12, (b * f - c * e) / den, np.nan)
            t = np.where(den > 1e-12, (a * f - b * e) / den, np.nan)
        return 0.5 * ((o[0] + s[:, None] * d1) + (o[1] + t[:, None] * d2))

    def __repr__(self) -> str:
        return (f"StereoEyes(neck={np.round(self.neck, 3).tolist()}, tilt={self.tilt:.3g}, "
                f"version={self.version:.3g}, vergence={self.vergence:.3g})")
