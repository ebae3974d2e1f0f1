"""The world of the WAM placing experiment: plate and bucket geometry, success criteria, the teacher.

:class:`Scene` holds the geometry [m], in the WAM's base frame: the target ξ* (the orange's
release point on the plate, and the bucket's bottom), the box of start points, and the bucket
that replaces the plate — a cylinder of inner radius ``bucket_radius`` whose rim is
``rim_height`` above the target, which can only be entered from above.

Success criteria: a trajectory (n, 3) *reaches the plate* if it ends within ``reach_tol`` of the
target (:meth:`Scene.reaches_target`); it *ends in the bucket* if, in addition, it never enters
the bucket's wall zone — horizontal distance to the axis in [R, R + ``wall_margin``] below the
rim plus ``clearance`` (:meth:`Scene.ends_in_bucket`).

The teachers: :func:`bezier_path` is a demonstrator's path to the plate (a quadratic Bézier
curve through a low control point at the side, minimum-jerk time law);
:func:`teacher_velocity` is the motion a teacher imposes near the bucket (up over the rim, then
down into it) and how strongly it pushes. The protocol that uses them is :mod:`robots.placing`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from probmp.validation import check_array, check_int, check_positive, check_random_state

__all__ = ["Scene", "bezier_path", "teacher_velocity"]


@dataclass
class Scene:
    """Geometry of the task [m], in the WAM's base frame.

    Attributes
    ----------
    target : ndarray (3,)
        ξ*: the orange's release point on the plate, and the bucket's bottom.
    start_centre, start_halfwidth : ndarray (3,)
        Start points are drawn uniformly in the box centre ± halfwidth.
    via : ndarray (3,)
        Control point of the demonstrated (plate) paths: a low approach from the side.
    via_noise : float
        Standard deviation of the demonstrations' control points.
    bucket_radius : float
        Inner radius R of the bucket.
    rim_height : float
        Height of the rim above the target.
    wall_margin, clearance : float
        The wall zone is R ≤ d_h ≤ R + wall_margin, z < rim + clearance (the orange's size).
    reach_tol : float
        A trajectory reaches the target if it ends within this distance.
    entry_height : float
        The teacher lifts the orange to this height above the target before descending.
    teach_radius, teach_ramp : float
        β = 1 within ``teach_radius`` of the bucket's axis, ramping to 0 over ``teach_ramp``.
    teacher_speed : float
        Speed of the teacher's motion [m/s].
    teacher_strength : float
        Largest β: the teacher nudges the robot (β < 1) rather than overriding it, so
        successive episodes also correct the states the partly corrected DS visits.
    """

    target: np.ndarray = field(default_factory=lambda: np.array([0.60, -0.25, 0.10]))
    start_centre: np.ndarray = field(default_factory=lambda: np.array([0.42, 0.30, 0.32]))
    start_halfwidth: np.ndarray = field(default_factory=lambda: np.array([0.05, 0.06, 0.04]))
    via: np.ndarray = field(default_factory=lambda: np.array([0.64, -0.02, 0.13]))
    via_noise: float = 0.015
    bucket_radius: float = 0.09
    rim_height: float = 0.15
    wall_margin: float = 0.04
    clearance: float = 0.02
    reach_tol: float = 0.025
    entry_height: float = 0.27
    teach_radius: float = 0.30
    teach_ramp: float = 0.10
    teacher_speed: float = 0.2
    teacher_strength: float = 0.8

    #: upper bound on the number of start points drawn at once (a sane size)
    MAX_STARTS = 1_000_000

    def __post_init__(self):
        for name in ("target", "start_centre", "via"):
            setattr(self, name, check_array(getattr(self, name), name, shape=(3,)).copy())
        self.start_halfwidth = check_array(self.start_halfwidth, "start_halfwidth", shape=(3,)).copy()
        if np.any(self.start_halfwidth < 0):
            raise ValueError(f"start_halfwidth must be >= 0, got {self.start_halfwidth}")
        for name in ("via_noise", "clearance"):
            check_positive(getattr(self, name), name, strict=False)
        for name in ("bucket_radius", "rim_height", "wall_margin", "reach_tol", "entry_height",
                     "teach_radius", "teach_ramp", "teacher_speed"):
            check_positive(getattr(self, name), name)
        if not 0.0 <= check_positive(self.teacher_strength, "teacher_strength", strict=False) <= 1.0:
            raise ValueError(f"teacher_strength must be in [0, 1], got {self.teacher_strength!r}")

    def _points(self, X, name="X"):
        X = check_array(X, name, min_rows=0)
        if X.ndim == 0 or X.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3), got {X.shape}")
        return X

    def _trajectory(self, traj):
        return check_array(traj, "traj", shape=(None, 3))

    def starts(self, n, random_state=None):
        """Start points drawn uniformly in the start box.

        Parameters
        ----------
        n : int
        random_state : None, int or Generator

        Returns
        -------
        ndarray (n, 3)
        """
        n = check_int(n, "n", minimum=0, maximum=self.MAX_STARTS)
        rng = check_random_state(random_state)
        return self.start_centre + rng.uniform(-1, 1, (n, 3)) * self.start_halfwidth

    def teaching_starts(self, n, random_state=None):
        """Teaching start points: the four corners of the box's x-y extent (at random heights)
        first, so that the corrections cover the start region, then uniform draws.

        Parameters
        ----------
        n : int
        random_state : None, int or Generator

        Returns
        -------
        ndarray (n, 3)
        """
        n = check_int(n, "n", minimum=0, maximum=self.MAX_STARTS)
        rng = check_random_state(random_state)
        starts = self.starts(n, rng)
        corners = np.array([[-1, -1], [1, 1], [-1, 1], [1, -1]], dtype=float)
        m = min(int(n), 4)
        starts[:m, :2] = self.start_centre[:2] + corners[:m] * self.start_halfwidth[:2]
        return starts

    def horizontal_distance(self, X):
        """Distance of points to the bucket's vertical axis.

        Parameters
        ----------
        X : array_like (..., 3)

        Returns
        -------
        ndarray (...)
        """
        X = self._points(X)
        return np.linalg.norm(X[..., :2] - self.target[:2], axis=-1)

    def in_wall_zone(self, X):
        """Which points would hit the bucket's wall or rim.

        Parameters
        ----------
        X : array_like (..., 3)

        Returns
        -------
        ndarray of bool (...)
        """
        X = self._points(X)
        d = self.horizontal_distance(X)
        z = X[..., 2] - self.target[2]
        return (d >= self.bucket_radius) & (d <= self.bucket_radius + self.wall_margin) & (
            z < self.rim_height + self.clearance)

    def reaches_target(self, traj):
        """Whether a trajectory ends within ``reach_tol`` of the target.

        Parameters
        ----------
        traj : array_like (n, 3)

        Returns
        -------
        bool
        """
        return bool(np.linalg.norm(self._trajectory(traj)[-1] - self.target) < self.reach_tol)

    def ends_in_bucket(self, traj):
        """Whether a trajectory enters the bucket from above and ends at its bottom.

        Parameters
        ----------
        traj : array_like (n, 3)

        Returns
        -------
        bool
        """
        traj = self._trajectory(traj)
        return self.reaches_target(traj) and not bool(np.any(self.in_wall_zone(traj)))


def bezier_path(start, via, end, duration):
    """Quadratic Bézier path with a minimum-jerk time law: callable t -> (3,), with ``.velocity``.

    Parameters
    ----------
    start, via, end : array_like (3,)
    duration : float
        Time to traverse it [s]; the path is at rest at both ends.

    Returns
    -------
    callable
        ``path(t)`` -> position (3,), with the attribute ``path.velocity(t)`` -> velocity (3,).
    """
    A, B, C = (check_array(p, name, shape=(3,)) for p, name in ((start, "start"), (via, "via"), (end, "end")))
    T = check_positive(duration, "duration")

    def _s(t):
        tau = min(max(t / T, 0.0), 1.0)
        return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T

    def path(t):
        s = _s(t)[0]
        return (1 - s) ** 2 * A + 2 * (1 - s) * s * B + s**2 * C

    def velocity(t):
        s, sd = _s(t)
        return (2 * (1 - s) * (B - A) + 2 * s * (C - B)) * sd

    path.velocity = velocity
    return path


def _smoothstep(u):
    """3u² − 2u³ of u clipped to [0, 1] (elementwise)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def teacher_velocity(scene, X):
    """The teacher's intended motion near the bucket: up over the rim, then down into it.

    Parameters
    ----------
    scene : Scene
    X : array_like (n, 3)

    Returns
    -------
    v : ndarray (n, 3)
        Velocity towards the entry point above the bucket's centre (rising four times
        faster than it approaches), blended into a descent to the target once above the
        opening.
    beta : ndarray (n,)
        How strongly the teacher pushes at X (0 far from the bucket, ``teacher_strength``
        within ``teach_radius`` of its axis).
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    X = np.atleast_2d(check_array(X, "X"))
    if X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"X must have shape (n, 3) or (3,), got {np.shape(X)}")
    entry = scene.target + np.array([0.0, 0.0, scene.entry_height])

    def towards(p, lift=1.0, slow=0.05):
        d = p - X
        n = np.linalg.norm(d, axis=1, keepdims=True)
        d[:, 2] *= lift  # rise faster than approach while below the entry point
        m = np.linalg.norm(d, axis=1, keepdims=True)
        return scene.teacher_speed * d / np.maximum(m, 1e-12) * np.minimum(1.0, n / slow)

    d_h = scene.horizontal_distance(X)
    R = scene.bucket_radius
    # descend once over the opening, or once at the entry point
    above = np.maximum(_smoothstep((0.7 * R - d_h) / (0.35 * R)),
                       _smoothstep((0.05 - np.linalg.norm(X - entry, axis=1)) / 0.03))[:, None]
    # slowing down over the last 12 cm before the entry point, so that the orange does not
    # overshoot the opening
    v = (1 - above) * towards(entry, lift=4.0, slow=0.12) + above * towards(scene.target)
    beta = scene.teacher_strength * _smoothstep((scene.teach_radius + scene.teach_ramp - d_h) / scene.teach_ramp)
    return v, beta
