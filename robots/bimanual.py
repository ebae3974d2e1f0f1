"""Bi-manual skills with a stick on the iCub: learning phase, architectures, modulation, sequencer.

Report Sec. 2.3 (Figs. 12–13; Reinhart, Lemme & Steil, Humanoids 2012). A skill is represented
on four levels, each learned from the joint recordings of a few kinesthetic demonstrations
(:mod:`robots.bimanual_tutor`):

1. **Movement representation** g: the trajectory of the guiding hand's grasp point as a stable
   movement primitive — discrete motions as :class:`ds.seds.SEDS` (certified globally
   asymptotically stable, one per discrete segment), a periodic motion as
   :class:`ds.limit_cycle.LimitCycleDS` (a stable limit cycle; the report's "novel stabilization
   approach for dynamical movement primitives" is not specified in the report — the library
   represents it by these two certified forms, their sources in their modules).
2. **Task expansion** g → (T_r, T_l): an ELM (:class:`probmp.regression.elm.ELM`) from g to the
   guiding hand's orientation and the other hand's pose *in the guiding hand's frame* (position
   and rotation vector): 9 outputs.
3. **Modulation** (:class:`Modulation`): speed k (ξ̇ = k f(ξ)) and a homogeneous transform about
   the skill's origin o: g = o + d + R_z(θ) s (ξ − o) — shift d, rotation θ about the vertical,
   scale s. The scale acts on the movement only (late spatial modulation: the expansion reads the
   unscaled skill state ξ and the stick is rotated, never stretched).
4. **Redundancy resolution** p_h → q_h per arm: an ELM from the hand pose (position, rotation
   vector) to the arm's 7 joints, trained on the demonstrations' (FK(q), q) pairs — the tutor's
   way of holding the arms. At execution the learned q̂(p) is the start and the null-space
   posture of a few damped-least-squares steps (:meth:`robots.dual_arm.DualArm.ik`) that close
   the remaining task-space error on the kinematic model: the proprioceptive feedback loop of
   Fig. 13. ``refine_iter=0`` gives the learned map alone (reported as "open loop").

**Learning phase** (:func:`analyse`, :func:`learn_skill`): forward kinematics gives both hands'
poses; the guiding hand is the one with the larger spatial variance (trace of the covariance of
its positions); a skill is periodic when the velocity of the guiding hand passes the
autocorrelation test of :func:`periodicity` (a peak of the overlap-normalised autocorrelation
r(τ) ≥ :data:`PERIODIC_R` after its first zero crossing, with the positions returning,
median ‖p(t + τ) − p(t)‖ ≤ :data:`PERIODIC_RETURN` × the motion's extent); otherwise it is
cut into discrete motions at rests (speed below :data:`REST_FRACTION` of its peak for at least
:data:`REST_MIN` s; :func:`segments`).

The architectures, the sequencer and the execution checks are in :mod:`robots.bimanual_execution`.

**Holistic architecture** (:class:`robots.bimanual_execution.HolisticArchitecture`): one ELM from the modulated g straight
to (q_r, q_l), trained on the same demonstrations.

**Execution** (:class:`robots.bimanual_execution.Sequencer`): skills unroll in skill coordinates under the modulation; a
modulation signal is followed through a first-order filter (time constant ``tau_mod``), so a new
placement mid-skill moves the skill without a jump; each skill starts and a periodic skill stops
through a minimum-jerk speed gate of ``ramp`` s, and at a switch between two skills the hand
poses blend over ``ramp`` s from where the previous skill left them to the new skill's expansion
(:func:`robots.bimanual_execution.blend_poses`; the next skill starts from the point where its guiding hand is), so
transitions are smooth; discrete skills end
when within ``tol`` of their target, periodic ones after ``n_cycles`` or on an external signal.
The executed joint motion is checked kinematically against the stick
(:meth:`robots.dual_arm.Stick.errors`); :func:`robots.bimanual_execution.simulate_in_plant` tracks it on
the Drake iCub.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

from probmp.validation import check_array, check_float, check_positive
from robots.dual_arm import ARMS, DualArm, check_arm, check_arms

__all__ = ["PERIODIC_R", "PERIODIC_RETURN", "REST_FRACTION", "REST_MIN", "SEGMENT_MIN", "Analysis", "Modulation", "Skill",
           "analyse", "periodicity", "segments", "learn_skill", "learn_redundancy", "RedundancyResolution"]

PERIODIC_R = 0.7          # autocorrelation peak needed for "periodic"
PERIODIC_RETURN = 0.3     # ... with positions returning within this fraction of the extent
REST_FRACTION = 0.15     # speed below this fraction of the peak is rest
REST_MIN = 0.2            # [s] shortest rest that separates two discrete motions
SEGMENT_MIN = 0.25        # a motion moves at least this fraction of the largest motion's displacement
_SMOOTH = 9               # Savitzky-Golay window (samples) of positions and velocities
_REST_WINDOW = 15         # ... of the speed that finds the rests


def _other(arm):
    return "left" if arm == "right" else "right"


def _smooth(x, dt, deriv=0, window=_SMOOTH):
    w = min(window, len(x) - (1 - len(x) % 2))
    return savgol_filter(x, w, 3, deriv=deriv, delta=dt, axis=0)


# ------------------------------------------------------------------ analysis
def periodicity(p, dt):
    """The autocorrelation test of periodic motion on positions p (n, 3) sampled at dt.

    r(τ) = Σ v_t·v_{t+τ} / √(Σ|v_t|² Σ|v_{t+τ}|²) over the overlap t = 0 … n − 1 − τ, for lags up to
    n/2 (at least two periods in the data), v the smoothed velocity.

    Returns
    -------
    r_peak : float
        The largest r(τ) after the first zero crossing of r (0 when r never crosses zero).
    period : float
        Its lag [s] (nan without a crossing).
    return_ratio : float
        Median ‖p(t + τ) − p(t)‖ at that lag over the extent of p (the largest per-axis range).
    """
    p = check_array(p, "p", ndim=2)
    dt = check_positive(dt, "dt")
    if p.shape[1] != 3 or len(p) < 8:
        raise ValueError(f"p must have shape (n, 3) with n >= 8, got {p.shape}")
    v = _smooth(p, dt, 1)
    n = len(v)
    lags = np.arange(1, n // 2)
    r = np.empty(len(lags))
    for i, k in enumerate(lags):
        a, b = v[:-k], v[k:]
        r[i] = np.sum(a * b) / max(np.sqrt(np.sum(a * a) * np.sum(b * b)), 1e-300)
    neg = np.flatnonzero(r < 0)
    if len(neg) == 0:
        return 0.0, float("nan"), float("nan")
    i = neg[0] + int(np.argmax(r[neg[0]:]))
    k = lags[i]
    extent = max(float(np.max(np.ptp(p, axis=0))), 1e-12)
    ret = float(np.median(np.linalg.norm(p[k:] - p[:-k], axis=1))) / extent
    return float(r[i]), float(k * dt), ret


def segments(p, dt):
    """Discrete motions of positions p (n, 3): index ranges [start, end) cut at the rests.

    Rest: the speed (Savitzky-Golay, 15 samples, cubic) below :data:`REST_FRACTION` of its peak. A run of motion is a segment;
    runs separated by a rest shorter than :data:`REST_MIN` are one segment; a segment shorter than
    :data:`REST_MIN` or whose end-to-end displacement is below :data:`SEGMENT_MIN` of the largest
    segment's (a burst of sensor noise at rest) is dropped. Each segment reaches
    back and forward to the middle of the rests around it (to the ends of the recording at the
    ends).
    """
    p = check_array(p, "p", ndim=2)
    dt = check_positive(dt, "dt")
    if p.shape[1] != 3 or len(p) < 8:
        raise ValueError(f"p must have shape (n, 3) with n >= 8, got {p.shape}")
    speed = np.linalg.norm(_smooth(p, dt, 1, _REST_WINDOW), axis=1)
    moving = speed > REST_FRACTION * speed.max()
    edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(int), 0]))
    runs = [list(r) for r in edges.reshape(-1, 2)]
    merged = []
    for s, e in runs:
        if merged and (s - merged[-1][1]) * dt < REST_MIN:
            merged[-1][1] = e
        else:
            merged.append([s, e])
    merged = [r for r in merged if (r[1] - r[0]) * dt >= REST_MIN]
    # a run that hardly moves (a burst of sensor noise or tremor at rest) is not a motion
    ps = _smooth(p, dt, 0, _REST_WINDOW)
    disp = [np.linalg.norm(ps[min(e, len(p) - 1)] - ps[s]) for s, e in merged]
    merged = [r for r, dd in zip(merged, disp) if dd >= SEGMENT_MIN * max(disp)]
    out = []
    for i, (s, e) in enumerate(merged):
        lo = 0 if i == 0 else (merged[i - 1][1] + s) // 2
        hi = len(p) if i == len(merged) - 1 else (e + merged[i + 1][0]) // 2
        out.append((int(lo), int(hi)))
    return out


@dataclass
class Analysis:
    """The learning phase's analysis of one demonstration.

    Attributes
    ----------
    T : dict arm -> ndarray (n, 4, 4)
        Hand poses (forward kinematics of the recording).
    variance : dict arm -> float
        Spatial variance of each hand (trace of the covariance of its positions) [m²].
    guide : str
        The guiding hand (the larger variance).
    periodic : bool
    r_peak, period, return_ratio : float
        The periodicity test's numbers (:func:`periodicity`).
    segments : list of (int, int)
        Discrete motions (one entry, the whole recording, for a periodic skill).
    dt : float
    """

    T: dict
    variance: dict
    guide: str
    periodic: bool
    r_peak: float
    period: float
    return_ratio: float
    segments: list
    dt: float


def _check_demo(demo):
    for name in ("t", "q_right", "q_left"):
        if not hasattr(demo, name):
            raise TypeError(f"demo must have t, q_right and q_left (a robots.bimanual_tutor.BimanualDemo), "
                            f"got {type(demo).__name__}")
    t = check_array(demo.t, "demo.t", ndim=1)
    if len(t) < 20:
        raise ValueError(f"demo.t must hold at least 20 samples, got {len(t)}")
    for name in ("q_right", "q_left"):
        check_array(getattr(demo, name), f"demo.{name}", shape=(len(t), 7))
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("demo.t must be increasing with a constant period")
    return float(dt.mean())


def analyse(demo, arms: DualArm) -> Analysis:
    """The learning phase's analysis of a demonstration (joint recordings only).

    Parameters
    ----------
    demo : object with t (n,), q_right, q_left (n, 7)
    arms : robots.dual_arm.DualArm

    Returns
    -------
    Analysis
    """
    check_arms(arms)
    dt = _check_demo(demo)
    T = {"right": arms.fk("right", demo.q_right), "left": arms.fk("left", demo.q_left)}
    var = {a: float(np.trace(np.cov(T[a][:, :3, 3].T))) for a in ARMS}
    guide = max(var, key=var.get)
    p = T[guide][:, :3, 3]
    r, period, ret = periodicity(p, dt)
    periodic = bool(r >= PERIODIC_R and ret <= PERIODIC_RETURN)
    segs = [(0, len(p))] if periodic else segments(p, dt)
    return Analysis(T, var, guide, periodic, r, period, ret, segs, dt)


# ------------------------------------------------------------ modulation
@dataclass(frozen=True)
class Modulation:
    """Modulation signals of a skill: speed and a placement (shift, rotation about z, scale).

    Attributes
    ----------
    speed : float
        Time scaling k > 0 (ξ̇ = k f(ξ)).
    shift : tuple of 3 floats
        d [m].
    angle : float
        θ [rad], rotation about the vertical through the skill's origin.
    scale : float
        s > 0, of the movement about the origin.
    """

    speed: float = 1.0
    shift: tuple = (0.0, 0.0, 0.0)
    angle: float = 0.0
    scale: float = 1.0

    def __post_init__(self):
        check_positive(self.speed, "speed")
        check_positive(self.scale, "scale")
        check_float(self.angle, "angle", minimum=-np.pi, maximum=np.pi)
        check_array(self.shift, "shift", shape=(3,))

    def vector(self) -> np.ndarray:
        """[speed, d_x, d_y, d_z, θ, log s] (6,): the filtered signal."""
        return np.r_[self.speed, np.asarray(self.shift, float), self.angle, np.log(self.scale)]


def _rz(theta):
    theta = np.atleast_1d(theta)
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((len(theta), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def _poses(R, p):
    T = np.tile(np.eye(4), (len(p), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


# -------------------------------------------------------------------- skill
@dataclass
class Skill:
    """A learned skill: primitives of g, the task expansion, the guide and the origin.

    Attributes
    ----------
    name : str
    guide : str
    periodic : bool
    primitives : list of DynamicalSystem
        One LimitCycleDS, or one SEDS per discrete segment, in order.
    expansion : probmp.regression.elm.ELM
        g (3,) -> [guide rotation vector (3), other hand's position (3) and rotation vector (3) in
        the guide's frame].
    origin : ndarray (3,)
        o, the centre of the placement transform (start of the first segment, or the cycle's
        centre).
    start : ndarray (3,)
        Mean start of the demonstrations' g.
    duration : float
        Mean duration of the demonstrations [s].
    R_ref : ndarray (2, 3, 3)
        Reference rotations of the guide's orientation and of the other hand's relative
        orientation (the first demonstration's first sample): the expansion's rotation vectors
        are relative to them (far from the rotation vectors' wrap at π).
    analyses : list of Analysis
    """

    name: str
    guide: str
    periodic: bool
    primitives: list
    expansion: object
    origin: np.ndarray
    start: np.ndarray
    duration: float
    R_ref: np.ndarray
    analyses: list = field(repr=False)

    def expand(self, xi, modulation=None):
        """Hand poses for skill states ξ (n, 3) under modulation (per row or one).

        Parameters
        ----------
        xi : ndarray (n, 3)
        modulation : Modulation, ndarray (n, 6) of :meth:`Modulation.vector` rows, or None

        Returns
        -------
        dict arm -> ndarray (n, 4, 4), and the guide's modulated positions g (n, 3)
        """
        xi = check_array(xi, "xi", ndim=2)
        mv = _modulation_rows(modulation, len(xi))
        R_z = _rz(mv[:, 4])
        g = self.origin + mv[:, 1:4] + (R_z @ (np.exp(mv[:, 5])[:, None] * (xi - self.origin))[:, :, None])[:, :, 0]
        out = self.expansion.predict(xi)
        R_g = R_z @ self.R_ref[0] @ Rotation.from_rotvec(out[:, :3]).as_matrix()
        T_g = _poses(R_g, g)
        T_o = T_g @ _poses(self.R_ref[1] @ Rotation.from_rotvec(out[:, 6:9]).as_matrix(), out[:, 3:6])
        return {self.guide: T_g, _other(self.guide): T_o}, g

    def unmodulate(self, g, modulation_row):
        """The skill state ξ (3,) whose modulated guide position is g (3,) under one modulation row (6,)."""
        g = check_array(g, "g", shape=(3,))
        m = check_array(modulation_row, "modulation_row", shape=(6,))
        return self.origin + _rz(m[4])[0].T @ (g - self.origin - m[1:4]) / np.exp(m[5])


def _modulation_rows(modulation, n):
    if modulation is None:
        modulation = Modulation()
    if isinstance(modulation, Modulation):
        return np.tile(modulation.vector(), (n, 1))
    return check_array(modulation, "modulation", shape=(n, 6))


def learn_skill(demos, arms: DualArm, name: str = "skill", n_components: int = 3, refine: bool = True,
                random_state=0) -> Skill:
    """The learning phase for one skill from its demonstrations (joint recordings only).

    Parameters
    ----------
    demos : list of demonstrations (t, q_right, q_left)
    arms : robots.dual_arm.DualArm
    name : str
    n_components : int
        Gaussians per SEDS primitive.
    refine : bool
        SEDS's nonconvex refinement.
    random_state : int

    Returns
    -------
    Skill

    Raises
    ------
    ValueError
        When the demonstrations disagree on the guiding hand, on periodicity or on the number of
        discrete motions.
    """
    from ds.limit_cycle import LimitCycleDS
    from ds.seds import SEDS
    from probmp.regression.elm import ELM

    if not isinstance(demos, (list, tuple)) or len(demos) < 1:
        raise ValueError(f"demos must be a non-empty list of demonstrations, got {type(demos).__name__}")
    check_arms(arms)
    an = [analyse(d, arms) for d in demos]
    guides = {a.guide for a in an}
    kinds = {(a.periodic, len(a.segments)) for a in an}
    if len(guides) != 1 or len(kinds) != 1:
        raise ValueError(f"demos disagree: guiding hands {sorted(guides)}, (periodic, segments) {sorted(kinds)}")
    guide = an[0].guide
    periodic, n_seg = kinds.pop()
    dt = an[0].dt
    G = [a.T[guide][:, :3, 3] for a in an]
    prims = []
    if periodic:
        X = np.concatenate([_smooth(g, dt) for g in G])
        V = np.concatenate([_smooth(g, dt, 1) for g in G])
        prims.append(LimitCycleDS().fit(X, V))
        origin = prims[0].center_.copy()
    else:
        for k in range(n_seg):
            parts = [g[a.segments[k][0]:a.segments[k][1]] for g, a in zip(G, an)]
            target = np.mean([p[-1] for p in parts], axis=0)
            X = [_smooth(p, dt) - p[-1] + target for p in parts]
            V = [_smooth(p, dt, 1) for p in parts]
            prims.append(SEDS(n_components=n_components, refine=refine, max_iter=60,
                              random_state=random_state).fit(X, V, target=target))
        origin = np.mean([g[0] for g in G], axis=0)
    # task expansion: in the guiding hand's frame
    X, Y = [], []
    R_ref = None
    for a in an:
        Tg, To = a.T[guide], a.T[_other(guide)]
        rel = np.linalg.solve(Tg, To)
        if R_ref is None:
            R_ref = np.stack([Tg[0, :3, :3], rel[0, :3, :3]])
        X.append(Tg[:, :3, 3])
        Y.append(np.concatenate([_rotvec(R_ref[0], Tg[:, :3, :3]), rel[:, :3, 3], _rotvec(R_ref[1], rel[:, :3, :3])],
                                axis=1))
    expansion = ELM(n_hidden=80, random_state=random_state).fit(np.concatenate(X), np.concatenate(Y))
    return Skill(name, guide, periodic, prims, expansion, origin, np.mean([g[0] for g in G], axis=0),
                 float(np.mean([len(g) * dt for g in G])), R_ref, an)


def _rotvec(R_ref, R):
    """Rotation vectors of R_refᵀ R (n, 3)."""
    return Rotation.from_matrix(R_ref.T @ R).as_rotvec()


@dataclass
class RedundancyResolution:
    """Learned redundancy resolution of both arms (built by :func:`learn_redundancy`).

    Attributes
    ----------
    maps : dict arm -> probmp.regression.elm.ELM
        Pose features [position (3), rotation vector of R_refᵀ R (3)] -> the arm's joints (7).
    R_ref : dict arm -> ndarray (3, 3)
        Reference orientation of each hand (its first training sample).
    """

    maps: dict
    R_ref: dict

    def features(self, arm, T):
        """Pose features of hand poses T (n, 4, 4) -> (n, 6)."""
        return np.concatenate([T[:, :3, 3], _rotvec(self.R_ref[arm], T[:, :3, :3])], axis=1)

    def predict(self, arm, T):
        """The learned joints q̂(p) (n, 7) for hand poses T (n, 4, 4)."""
        check_arm(arm)
        T = check_array(T, "T", ndim=3)
        return self.maps[arm].predict(self.features(arm, T))


def learn_redundancy(demos, arms: DualArm, n_hidden: int = 150, random_state=0) -> dict:
    """Each arm's learned redundancy resolution: an ELM from the hand pose to the arm's joints.

    Parameters
    ----------
    demos : list of demonstrations (any skills)
    arms : robots.dual_arm.DualArm
    n_hidden : int
    random_state : int

    Returns
    -------
    RedundancyResolution
    """
    from probmp.regression.elm import ELM

    if not isinstance(demos, (list, tuple)) or len(demos) < 1:
        raise ValueError("demos must be a non-empty list of demonstrations")
    check_arms(arms)
    for d in demos:
        _check_demo(d)
    maps, R_ref = {}, {}
    res = RedundancyResolution(maps, R_ref)
    for arm in ARMS:
        Q = np.concatenate([getattr(d, f"q_{arm}") for d in demos])
        T = arms.fk(arm, Q)
        R_ref[arm] = T[0, :3, :3].copy()
        maps[arm] = ELM(n_hidden=n_hidden, random_state=random_state).fit(res.features(arm, T), Q)
    return res
