"""The catch's geometry and its judge: grasp volume, palm crossings, grasp window (:mod:`robots.catching`).

One concept: whether a hand pose holds the object. On the object's **true** flight
:meth:`CatchJudge.outcome` judges a throw the loop ran and names the failure; on a **predicted**
flight the same geometry is the loop's palm test of a candidate grasp — whether the object comes into
the palm (:meth:`CatchJudge.comes_into_palm`) and for how long it stays in the grasp volume
(:meth:`CatchJudge.grasp_window`) — each one compiled call (:mod:`robots._catching_kernels`) beside
its numpy reference (``compiled=False``). The robot's knowledge of the object is the grasp region's
geometry (:func:`robots.workspace.grasp_region`: the handle's extent and radius), the judge's own.

Outcome (:class:`robots.catch_settings.CatchOutcome`, :meth:`CatchJudge.outcome`). The fingers **close** at the first control step where the
closure reaches ``close_at`` = min(``close_level``, the blocking closure of the object's width
:data:`robots.hand.OBJECT_WIDTH`): a handle narrower than the closed aperture is trapped at
``close_level``; a wider object (the bottles on the LWR's hand) stops the fingers where the
aperture equals its width, so the fingers are on it at that closure and cannot close further.
The catch succeeds when, at that step, the hand pose in the object's (true) frame lies in the
object's grasp region (:func:`robots.workspace.in_grasp_region` with 2 cm and 20°: the object's
grasp segment within 2 cm of the palm's grasp point, the hand within 20° of a demonstrated grasp
orientation) and the object has not come through the palm before, in the object's frame or, with ``symmetric``, in one of its symmetric images
(:func:`object_symmetries`: the bottles' body grasped upside down). A failure gets one cause, checked in this order: ``tracking_lost`` (the tracker
never had an estimate), ``not_catchable`` (the planner never found a catch), ``late`` (the
object was in the grasp volume before the fingers closed, or they never closed),
``fingers_hit`` (the object came through the palm before the fingers closed —
:meth:`CatchJudge.palm_crossings` — or the fingers closed on it among them — the region with
``finger_length`` and 45° — but out of the grasp volume), ``posture_limits`` (the catch posture was not reached at
T — more than 2 cm or 20° from the planned hand pose: too far from the start for the time left,
or beyond the joint limits), ``torque_limit`` (the inverse dynamics asked for more
than a joint's effort limit, estimated every 10 ms from the logged motion), ``missed`` (the
hand closed where the object was not: prediction or tracking error). (On a throw the planner calls not catchable, or on bad input, the loop sends the arm to its rest
posture, with no exception: the judge then says ``not_catchable``.)
"""

from __future__ import annotations

import math

import numpy as np

from probmp.rotations import quat_to_matrix
from probmp.validation import check_array
from robots.catch_settings import CatchOutcome, CatchSettings
from robots.hand import OBJECT_WIDTH, Hand
from robots.ik import rotation_error
from robots.throws import GRAVITY, Throw
from robots.workspace import grasp_region, in_grasp_region

__all__ = ["CatchJudge", "object_frames", "object_poses", "object_symmetries"]


def object_frames(states) -> np.ndarray:
    """The object's frames (..., 4, 4) (origin at its grasp point) of flight states (..., >= 7): position,
    unit quaternion (w, x, y, z), ..."""
    x = check_array(states, "states")
    if x.shape[-1] < 7:
        raise ValueError(f"states must hold a position and a quaternion in their last axis (>= 7), got shape {x.shape}")
    O = np.zeros(x.shape[:-1] + (4, 4))
    O[..., 3, 3] = 1.0
    O[..., :3, :3], O[..., :3, 3] = quat_to_matrix(x[..., 3:7]), x[..., :3]
    return O


def object_poses(throw: Throw) -> np.ndarray:
    """World poses (T, 4, 4) of the object's frame (origin at the grasp point) along a throw."""
    if not isinstance(throw, Throw):
        raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
    return object_frames(np.concatenate([throw.position, throw.quaternion], axis=1))


def object_symmetries(obj: str) -> list:
    """The rigid motions F (4, 4) of the object's frame that map its grasped part onto itself, so that a
    hand pose X grasps the object in the frame O when it grasps it in O F: the identity, and for the
    bottles the half turn about the object's x through the middle of the grasp segment (the body,
    a cylinder, grasped upside down: the hand's x against the bottle's axis). The hammer's and the
    racket's handles are not symmetric (their grasp region faces away from the head).

    Parameters
    ----------
    obj : str

    Returns
    -------
    list of ndarray (4, 4)
    """
    from robots.catch_hold import grasp_geometry

    if obj not in OBJECT_WIDTH:
        raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
    out = [np.eye(4)]
    if obj.startswith("bottle"):
        _, (lo, hi) = grasp_geometry(obj)
        F = np.diag([1.0, -1.0, -1.0, 1.0])
        F[2, 3] = lo + hi        # z -> (lo + hi) - z: the segment's middle fixed
        out.append(F)
    return out


def _poses_and_state(poses, state):
    """Checked hand poses (n, 4, 4) and flight state (13,) of the palm test and the grasp window."""
    x = check_array(state, "state", shape=(13,))
    X = check_array(poses, "poses")
    if X.ndim != 3 or X.shape[-2:] != (4, 4):
        raise ValueError(f"poses must be (n, 4, 4) hand poses, got shape {X.shape}")
    return X, x


def _flown(x, tau):
    """The object's frames (k, 4, 4) flown from the flight state x (13,) by tau (k, 1) seconds (negative: back):
    p + v τ + ½ g τ², q ⊗ exp(ω τ) (ω in the object frame)."""
    from probmp.rotations import quat_exp, quat_multiply

    return object_frames(np.concatenate([x[:3] + x[7:10] * tau + 0.5 * GRAVITY * tau ** 2,
                                         quat_multiply(x[3:7], quat_exp(x[10:13] * tau))], axis=1))


class CatchJudge:
    """The catch's geometry for one robot, object and hand (module docstring).

    Parameters
    ----------
    robot : robots.plant.Robot
        For the torque check.
    obj : str
        Object name of :mod:`robots.throws`.
    hand : robots.hand.Hand
    settings : robots.catch_settings.CatchSettings
        Its ``dt``, ``close_level``, ``symmetric``, ``look_back`` and ``window_span``.

    Attributes
    ----------
    close_at : float
        The closure at which the fingers count as closed: min(``close_level``, the hand's blocking
        closure of the object's width).
    symmetries : list of ndarray (4, 4)
        The object's symmetries the judging uses (:func:`object_symmetries` with ``settings.symmetric``,
        else the identity alone).
    """

    def __init__(self, robot, obj: str, hand, settings):
        if obj not in OBJECT_WIDTH:
            raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
        if not isinstance(hand, Hand):
            raise TypeError(f"hand must be a robots.hand.Hand, got {type(hand).__name__}")
        if not isinstance(settings, CatchSettings):
            raise TypeError(f"settings must be a CatchSettings, got {type(settings).__name__}")
        self.robot, self.obj, self.hand, self.settings = robot, obj, hand, settings
        self.close_at = min(hand.blocking_closure(OBJECT_WIDTH[obj]), settings.close_level)
        self.symmetries = object_symmetries(obj) if settings.symmetric else [np.eye(4)]
        self._palm = self._palm_geometry()
        self._window = self._window_constants()

    def grasp_window(self, poses, state, compiled: bool = True) -> np.ndarray:
        """How long [s] the object, on its predicted flight around the catch, is in the grasp volume of a hand
        held still at each world pose: the object flown from its predicted state at the catch over
        ±``window_span`` (p + v τ + ½ g τ², q ⊗ exp(ω τ), steps of ``dt``) and the judge's grasp-volume test
        (2 cm, 20°, :meth:`grasp_state`) on each step; the time the fingers' closure has to fall in.

        Parameters
        ----------
        poses : ndarray (n, 4, 4)
        state : ndarray (13,)
            Position, unit quaternion, velocity, ω at the catch.
        compiled : bool
            One compiled call (:func:`robots._catching_kernels.grasp_window`, default); False: this method's
            numpy code, its reference (the same answers; tests/test_catching_kernels.py).

        Returns
        -------
        ndarray (n,)
        """
        X, x = _poses_and_state(poses, state)
        s = self.settings
        tau = np.arange(-s.window_span, s.window_span + 0.5 * s.dt, s.dt)[:, None]
        if compiled:
            from robots._catching_kernels import grasp_window

            return grasp_window(x, np.ascontiguousarray(X), np.ascontiguousarray(tau[:, 0]), GRAVITY,
                                *self._window) * s.dt
        rel = np.linalg.solve(_flown(x, tau)[None], X[:, None])          # (n, m, 4, 4): the hand in the object frame
        return self._in_region(rel, 0.02, 20.0).sum(axis=1) * s.dt

    def comes_into_palm(self, poses, state, compiled: bool = True) -> np.ndarray:
        """Whether the object reaches a hand held still at each world pose without coming through its palm.

        The object's frames over the last ``look_back`` s before the catch, flown back from its predicted
        state there — p(T − τ) = p − v τ + ½ g τ², the orientation q ⊗ exp(−ω τ) (ω in the object frame,
        as the flight state holds it), 21 steps — and the judge's palm-crossing test on them
        (:meth:`palm_crossings`' geometry): the loop's prediction of a ``fingers_hit`` through the palm.

        Parameters
        ----------
        poses : ndarray (n, 4, 4)
        state : ndarray (13,)
            Position, unit quaternion, velocity, ω at the catch.
        compiled : bool
            One compiled call (:func:`robots._catching_kernels.comes_into_palm`, default); False: this
            method's numpy code, its reference (the same answers; tests/test_catching_kernels.py).

        Returns
        -------
        ndarray (n,) of bool
        """
        X, x = _poses_and_state(poses, state)
        if compiled:
            from robots._catching_kernels import comes_into_palm

            return comes_into_palm(x, np.ascontiguousarray(X), float(self.settings.look_back), GRAVITY, *self._palm)
        O = _flown(x, -np.linspace(self.settings.look_back, 0.0, 21)[:, None])
        return ~self._crossings(O[None], X.reshape(-1, 1, 4, 4)).any(axis=-1)

    def _palm_geometry(self):
        """The palm test's constants: the grasp segment's points along the object's z (m,), the palm's
        mid-plane z and the half sizes of its footprint widened by the object's radius [m]."""
        from robots.catch_hold import grasp_geometry, palm_box

        dist, (lo, hi) = grasp_geometry(self.obj)
        (sx, sy, _), z_mid = palm_box(self.obj, self.hand, dist)
        r = 0.5 * OBJECT_WIDTH[self.obj]
        z = np.zeros(1) if self.obj == "ball" else np.linspace(lo, hi, 9)
        return z, z_mid, 0.5 * sx + r, 0.5 * sy + r

    def _window_constants(self):
        """The grasp window kernel's constants after the flight: the symmetries' inverses (f, 4, 4) and the
        judge's grasp volume (2 cm, 20°) as :func:`robots._catching_kernels.grasp_window` takes it."""
        kind, s_lo, s_hi, dist, arc = grasp_region(self.obj)
        tol = np.deg2rad(20.0)
        return (np.ascontiguousarray(np.linalg.inv(np.asarray(self.symmetries, float))),
                ("handle", "body", "sphere").index(kind), s_lo, s_hi, dist, 0.02, np.cos(tol), arc + tol)

    def _crossings(self, O, X):
        """Per step: the object's grasp segment through the palm since the step before, for object frames O
        (..., n, 4, 4) and hand poses X broadcast against them (the core of :meth:`palm_crossings`)."""
        z, z_mid, hx, hy = self._palm
        R, p = X[..., :3, :3], X[..., :3, 3]
        rel_R = np.einsum("...ji,...jk->...ik", R, O[..., :3, :3])                   # object in the hand frame
        rel_p = np.einsum("...ji,...j->...i", R, O[..., :3, 3] - p)
        pts = rel_R[..., None, :, 2] * z[:, None] + rel_p[..., None, :]                 # (..., n, m, 3)
        h = pts[..., 2] - z_mid
        crossed = h[..., :-1, :] * h[..., 1:, :] < 0.0
        f = np.where(crossed, h[..., :-1, :] / np.where(crossed, h[..., :-1, :] - h[..., 1:, :], 1.0), 0.0)[..., None]
        at = pts[..., :-1, :, :2] + f * (pts[..., 1:, :, :2] - pts[..., :-1, :, :2])
        within = (np.abs(at[..., 0]) <= hx) & (np.abs(at[..., 1]) <= hy)
        hit = np.any(crossed & within, axis=-1)
        return np.concatenate([np.zeros(hit.shape[:-1] + (1,), bool), hit], axis=-1)

    def _object_frames(self, throw: Throw, t, X):
        """The object's true frames (n, 4, 4) at the loop's times t (n,) (the throw's nearest samples),
        and the hand poses X checked to be (n, 4, 4) (not for finiteness: a diverged run's poses judge as
        no catch, they do not raise)."""
        if not isinstance(throw, Throw):
            raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
        t = check_array(t, "t", ndim=1)
        X = check_array(X, "X", shape=(len(t), 4, 4), finite=False)
        k = np.clip(np.round(t / self.settings.dt).astype(int), 0, len(throw.t) - 1)
        return object_poses(throw)[k], X

    def grasp_state(self, throw: Throw, t, X):
        """Per control step: (in the grasp volume, among the fingers) of the hand poses X (n, 4, 4) at times t."""
        O, X = self._object_frames(throw, t, X)
        rel = np.linalg.solve(O, X)  # hand in the object frame
        return self._in_region(rel, 0.02, 20.0), self._in_region(rel, self.hand.finger_length, 45.0)

    def _in_region(self, rel, tol_pos, tol_deg):
        """Whether hand poses in the object frame rel (..., 4, 4) lie in the grasp region (``in_grasp_region``
        with ``tol_pos`` [m] and ``tol_deg`` [°]) of some equivalent object frame O F (:attr:`symmetries`)."""
        rel = rel.copy()
        rel[..., 3, :] = [0.0, 0.0, 0.0, 1.0]
        flat = rel.reshape(-1, 4, 4)
        inside = np.zeros(len(flat), dtype=bool)
        for F in self.symmetries:
            inside |= in_grasp_region(self.obj, np.linalg.solve(F, flat), tol_pos=tol_pos, tol_rot=np.deg2rad(tol_deg))
        return inside.reshape(rel.shape[:-2])

    def palm_crossings(self, throw: Throw, t, X) -> np.ndarray:
        """Per control step: whether the object's grasp segment went through the palm since the step before.

        The palm is the contact check's box (:func:`robots.catch_hold.palm_box`, in the hand frame);
        a crossing is a point of the segment (9 points; the ball's centre) passing its mid-plane
        between two steps within its footprint widened by the object's radius — the object came
        through the hand, which a real palm stops. (A lateral pass through the fingers is not judged.)

        Parameters
        ----------
        throw : Throw
        t : ndarray (n,)
        X : ndarray (n, 4, 4)
            The hand poses at the times t.

        Returns
        -------
        ndarray (n,) of bool
            False at the first step.
        """
        O, X = self._object_frames(throw, t, X)
        return self._crossings(O, X)

    def outcome(self, throw: Throw, t, X, closure, sim, plan, T: float, n_plans: int, safe: bool,
                tracked: bool) -> CatchOutcome:
        """Judge one throw the loop ran (module docstring, "Outcome").

        Parameters
        ----------
        throw : Throw
            The true flight.
        t : ndarray (n,)
            Control times [s].
        X : ndarray (n, 4, 4)
            The hand poses there.
        closure : ndarray (n,)
            The fingers' closure there.
        sim : robots.sim.SimResult
            The simulated motion (``t``, ``q``, ``v``), for the torque check.
        plan : ndarray (4, 4) or None
            The last committed hand pose (None: the loop never committed to a catch).
        T : float
            Its catch time [s].
        n_plans : int
            Plans the loop computed.
        safe : bool
            Whether the loop sent the arm to its rest posture (not catchable, or bad input).
        tracked : bool
            Whether the tracker ever had an estimate.

        Returns
        -------
        CatchOutcome
            Without the loop's timing and logs (the loop adds them).
        """
        c, res = closure, sim
        n = min(len(t), len(X), len(c))
        t, X, c = t[:n], X[:n], c[:n]
        inside, among = self.grasp_state(throw, t, X)
        closed = np.flatnonzero(c >= self.close_at)
        k_close = int(closed[0]) if closed.size else -1
        T = float(T) if plan is not None else math.nan
        pos_err = rot_err = math.nan
        if plan is not None and np.isfinite(T):
            kT = int(np.clip(np.searchsorted(t, T), 0, n - 1))
            pos_err = float(np.linalg.norm(X[kT, :3, 3] - plan[:3, 3]))
            rot_err = float(np.linalg.norm(rotation_error(plan[:3, :3], X[kT, :3, :3])))
        base = dict(close_time=float(t[k_close]) if k_close >= 0 else math.nan, plan_time=float(T),
                    n_plans=int(n_plans), position_error=pos_err, t=t, X=X, closure=c, q=res.q[:n])
        through_palm = self.palm_crossings(throw, t, X)[:k_close + 1 if k_close >= 0 else n].any()
        if k_close >= 0 and inside[k_close] and not through_palm and plan is not None and not safe:
            return CatchOutcome(True, None, **base)
        # failure causes, in order
        was_inside = inside[:k_close].any() if k_close >= 0 else inside.any()
        if not tracked:
            cause = "tracking_lost"
        elif plan is None or safe:
            cause = "not_catchable"
        elif through_palm:
            cause = "fingers_hit"
        elif was_inside:
            cause = "late"
        elif k_close >= 0 and among[k_close]:
            cause = "fingers_hit"
        elif pos_err > 0.02 or rot_err > np.deg2rad(20.0):
            cause = "posture_limits"
        elif self._over_torque(res, T):
            cause = "torque_limit"
        elif k_close < 0:
            cause = "late"
        else:
            cause = "missed"
        return CatchOutcome(False, cause, **base)

    def torque_ratios(self, res, T, step: int = 10) -> np.ndarray:
        """max_j |τ_j| / effort_limit_j of the inverse-dynamics torque τ = M(q) q̈ + C(q, q̇) q̇ + τ_g(q)
        at the logged states every ``step`` ms up to T (q̈ by central differences), one per sample."""
        r = self.robot
        if not np.isfinite(T):
            return np.zeros(0)
        kT = int(np.clip(np.searchsorted(res.t, T), 1, len(res.t) - 2))
        out = []
        for k in range(step, kT, step):
            qdd = (res.v[k + 1] - res.v[k - 1]) / (res.t[k + 1] - res.t[k - 1])
            tau = r.mass_matrix(res.q[k]) @ qdd + r.bias_torques(res.q[k], res.v[k])
            out.append(float(np.max(np.abs(tau) / r.effort_limits)))
        return np.asarray(out)

    def _over_torque(self, res, T) -> bool:
        """Whether the inverse-dynamics torque at the logged states (every 10 ms up to T) exceeds the limits."""
        return bool(np.any(self.torque_ratios(res, T) > 1.0))
