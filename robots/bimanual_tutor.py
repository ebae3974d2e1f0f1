"""A simulated tutor who teaches the iCub bi-manual skills with a stick (the exploration phase).

The iCub holds a stick in both hands (the grip of :class:`robots.dual_arm.Stick`, set at the
grasp posture :data:`GRASP_POSTURE`, the same joint values on both arms, so the hands are
mirror images of each other, L ≈ 0.31 m apart); its arms are in joint impedance and the tutor
moves them through a skill. The joint angles of both arms are recorded at ``dt`` (50 Hz). The
learner (:mod:`robots.bimanual`) sees :attr:`BimanualDemo.q_right`, :attr:`BimanualDemo.q_left`
and :attr:`BimanualDemo.t` only; :attr:`BimanualDemo.truth` holds the tutor's parameters, for
evaluation.

The tutor's model, written down (``random_state`` draws every random number):

* **Guiding hand.** The tutor leads the stick by one hand (``guide``). Its grasp point follows a
  path p_g(t); the other hand's grasp point is pulled along at a fraction α (``follow``) of that
  displacement, p_o,nom(t) = p_o(0) + α (p_g(t) − p_g(0)), and kept on the stick:
  u = (p_o,nom − p_g)/‖·‖, p_o = p_g + L u. The stick turns by the smallest rotation R_s(t) that
  takes u(0) to u(t), and both hands turn with it (R_h(t) = R_s(t) R_h(0)), so the hands' relative
  pose stays the grip exactly. The guiding hand moves farther: its spatial variance is the larger.
* **Paths** (p_g(0) the guide's grasp point; s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ the minimum-jerk profile):
  ``"discrete"`` — lift and carry, p_g = p_g(0) + (Δ_x s(τ^1.3), Δ_y s(τ^1.3), Δ_z s(τ^0.75)),
  τ = t/T: the stick rises first and is carried after (a curved, rest-to-rest motion);
  ``"periodic"`` — stirring, an ellipse in the horizontal plane, p_g = p_g(0) + (a (1 − cos φ),
  b sin φ, c sin 2φ), with the phase φ(t) speeding up from rest over the first 0.6 s and slowing
  to rest over the last 0.6 s, ``n_cycles`` cycles of period T_p;
  ``"sequence"`` — two discrete motions (lift and carry by Δ₁, then put down by Δ₂) separated by
  a pause at rest.
* **Human-like variability** per demonstration: every amplitude ×(1 + 0.08 ε), durations and
  periods ×(1 + 0.08 ε), α + 0.04 ε, pause + 0.1 ε s (at least 0.4 s), the start point shifted by 4 mm ε, and a
  tremor: per axis, the sum of three sinusoids of 0.5–1.5 Hz with random phases, 0.2 mm each (ε
  standard normal).
* **Redundancy resolution** (the tutor's way of holding the arms, which the learner must pick
  up): each arm's configuration solves the hand pose by damped least squares
  (:meth:`robots.dual_arm.DualArm.ik`) with a null-space spring to the posture
  q_p = GRASP_POSTURE + (shoulder roll 1.5 rad/m, elbow −1.0 rad/m)·(hand height change) + a
  per-demonstration offset of the shoulder yaw (0.03 rad ε): elbows out as the hands rise.
* **Feasibility.** The iCub's wrists have small ranges; where an arm cannot reach the pose
  (IK error > 0.5 mm or 0.5 mrad) the tutor, like a person feeling the arm stop, makes the motion
  smaller: the amplitudes shrink by 15% and the demonstration is redone (at most 8 times).
* **Recording**: joint encoders with Gaussian noise ``noise_q`` (default 3·10⁻⁴ rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from probmp.validation import check_int, check_positive, check_random_state
from robots.dual_arm import ARMS, DualArm, Stick, check_arm

__all__ = ["GRASP_POSTURE", "SKILL_KINDS", "BimanualDemo", "Tutor", "default_skill", "random_skill"]

#: the arm configuration (both arms) at which the stick is grasped
GRASP_POSTURE = np.array([-0.6, 0.3, 0.0, 1.3, -0.5, -0.5, 0.05])
SKILL_KINDS = ("discrete", "periodic", "sequence")

_POSTURE_GAIN = np.array([0.0, 1.5, 0.0, -1.0, 0.0, 0.0, 0.0])   # rad per m of hand height


@dataclass
class BimanualDemo:
    """One demonstration: the recorded joint angles of both arms.

    Attributes
    ----------
    t : ndarray (n,)
    q_right, q_left : ndarray (n, 7)
        Recorded joint angles (with encoder noise) — all the learner sees, with ``t``.
    skill : str
        The skill's name.
    truth : dict
        The tutor's parameters (kind, guide, follow, amplitudes, ...) and the noise-free hand
        poses ``T_right``, ``T_left`` (n, 4, 4), for evaluation only.
    """

    t: np.ndarray
    q_right: np.ndarray
    q_left: np.ndarray
    skill: str
    truth: dict = field(repr=False)


def default_skill(kind: str, guide: str = "right") -> dict:
    """The taught skills' parameters (before the per-demonstration variability).

    Parameters
    ----------
    kind : {"discrete", "periodic", "sequence"}
    guide : {"right", "left"}

    Returns
    -------
    dict
    """
    if kind not in SKILL_KINDS:
        raise ValueError(f"kind must be one of {SKILL_KINDS}, got {kind!r}")
    check_arm(guide)
    side = 1.0 if guide == "right" else -1.0       # y points to the robot's right
    if kind == "discrete":
        return {"kind": kind, "guide": guide, "follow": 0.35, "delta": [0.025, 0.025 * side, 0.05], "duration": 2.5}
    if kind == "periodic":
        return {"kind": kind, "guide": guide, "follow": 0.3, "radii": [0.025, 0.022, 0.005], "period": 1.6,
                "n_cycles": 4}
    return {"kind": kind, "guide": guide, "follow": 0.35, "delta": [0.02, 0.03 * side, 0.05],
            "delta2": [0.02, 0.02 * side, -0.05], "duration": 2.0, "pause": 0.6}


def random_skill(random_state=None) -> dict:
    """Skill parameters drawn from wider ranges than the taught ones (for the detection test).

    Kind and guiding hand uniform; follow α in [0.1, 0.45]; displacements and radii ×[0.6, 1.3]
    with random signs of the horizontal components; durations 1.8–3.2 s, periods 1.2–2.2 s,
    3–6 cycles, pauses 0.4–1.0 s.
    """
    rng = check_random_state(random_state)
    kind = SKILL_KINDS[rng.integers(3)]
    guide = ("right", "left")[rng.integers(2)]
    p = default_skill(kind, guide)
    p["follow"] = float(rng.uniform(0.1, 0.45))
    for key in ("delta", "delta2"):
        if key in p:
            d = np.array(p[key]) * rng.uniform(0.6, 1.3, 3)
            d[:2] *= rng.choice([-1.0, 1.0], 2)
            p[key] = d.tolist()
    if "radii" in p:
        p["radii"] = (np.array(p["radii"]) * rng.uniform(0.6, 1.3, 3)).tolist()
        p["period"] = float(rng.uniform(1.2, 2.2))
        p["n_cycles"] = int(rng.integers(3, 7))
    if "duration" in p:
        p["duration"] = float(rng.uniform(1.8, 3.2))
    if "pause" in p:
        p["pause"] = float(rng.uniform(0.4, 1.0))
    return p


def _mj(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)


def _smallest_rotation(u0, u):
    """Rotations (n, 3, 3) taking the unit vector u0 (3,) to the unit vectors u (n, 3)."""
    v = np.cross(u0, u)
    c = u @ u0
    K = np.zeros((len(u), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K -= np.swapaxes(K, 1, 2)
    return np.eye(3) + K + (K @ K) / (1.0 + c)[:, None, None]


class Tutor:
    """The simulated tutor of the module docstring.

    Parameters
    ----------
    arms : robots.dual_arm.DualArm, optional
    dt : float
        Recording period [s].
    noise_q : float
        Encoder noise [rad].
    """

    def __init__(self, arms=None, dt: float = 0.02, noise_q: float = 3e-4):
        self.dt = check_positive(dt, "dt")
        if self.dt > 0.1:
            raise ValueError(f"dt must be at most 0.1 s (a recording), got {dt!r}")
        self.noise_q = check_positive(noise_q, "noise_q", strict=False)
        if arms is not None and not isinstance(arms, DualArm):
            raise TypeError(f"arms must be a robots.dual_arm.DualArm, got {type(arms).__name__}")
        self.arms = DualArm() if arms is None else arms
        self.grasp = {a: self.arms.fk(a, GRASP_POSTURE)[0] for a in ARMS}
        self.stick = Stick.grasped(self.grasp["right"], self.grasp["left"])

    # ------------------------------------------------------------ the paths
    def _guide_path(self, p, t, rng, scale):
        """Displacement of the guiding hand's grasp point (n, 3) and the labels of the motion."""
        jit = lambda: 1.0 + 0.08 * rng.standard_normal()    # noqa: E731
        if p["kind"] == "periodic":
            a = scale * np.array(p["radii"]) * [jit(), jit(), jit()]
            T_p = p["period"] * jit()
            ramp = 0.6
            total = p["n_cycles"] * T_p + ramp        # the ramps cost half a period of phase each
            w = 2 * np.pi / T_p
            # phase speed: smooth ramps at both ends, integrated numerically
            gate = np.minimum(_mj(t / ramp), _mj((total - t) / ramp))
            phi = np.concatenate([[0.0], np.cumsum(0.5 * (gate[1:] + gate[:-1]) * np.diff(t))]) * w
            d = np.stack([a[0] * (1 - np.cos(phi)), a[1] * np.sin(phi), a[2] * np.sin(2 * phi)], axis=1)
            return d, total
        segs = [("delta", p["duration"] * jit())]
        if p["kind"] == "sequence":
            segs.append(("delta2", p["duration"] * jit()))
        d = np.zeros((len(t), 3))
        start, pause = 0.0, max(p.get("pause", 0.0) + 0.1 * rng.standard_normal(), 0.4)
        for key, T in segs:
            delta = scale * np.array(p[key]) * [jit(), jit(), jit()]
            tau = np.clip((t - start) / T, 0.0, 1.0)
            d += delta * np.stack([_mj(tau ** 1.3), _mj(tau ** 1.3), _mj(tau ** 0.75)], axis=1)
            start += T + pause
        return d, start - pause

    def _hand_poses(self, p, rng, scale):
        """Noise-free hand poses (dict arm -> (n, 4, 4)), the time grid and the total duration."""
        guide = p["guide"]
        other = "left" if guide == "right" else "right"
        # the duration first (the same draws again below, for the path itself)
        state = rng.bit_generator.state
        _, total = self._guide_path(p, np.zeros(1), rng, scale)
        rng.bit_generator.state = state
        t = np.arange(0.0, total + 0.5 + 1e-9, self.dt)     # 0.5 s at rest at the end
        d, _ = self._guide_path(p, t, rng, scale)
        alpha = p["follow"] + 0.04 * rng.standard_normal()
        start = 0.004 * rng.standard_normal(3)
        f = rng.uniform(0.5, 1.5, (3, 3))
        ph = rng.uniform(0, 2 * np.pi, (3, 3))
        tremor = 2e-4 * np.sum(np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]), axis=2)
        Tg0, To0 = self.grasp[guide], self.grasp[other]
        p_g = Tg0[:3, 3] + start + d + tremor
        u0 = To0[:3, 3] - Tg0[:3, 3]
        L = np.linalg.norm(u0)
        u0 = u0 / L
        p_o_nom = To0[:3, 3] + start + alpha * (d + tremor)
        u = p_o_nom - p_g
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        R_s = _smallest_rotation(u0, u)
        n = len(t)
        poses = {}
        for arm, pos in ((guide, p_g), (other, p_g + L * u)):
            T = np.tile(np.eye(4), (n, 1, 1))
            T[:, :3, :3] = R_s @ self.grasp[arm][:3, :3]
            T[:, :3, 3] = pos
            poses[arm] = T
        return t, poses, alpha

    # ------------------------------------------------------------- teaching
    def demonstrate(self, params: dict, random_state=None) -> BimanualDemo:
        """One demonstration of the skill ``params`` (:func:`default_skill`, :func:`random_skill`).

        Returns
        -------
        BimanualDemo

        Raises
        ------
        RuntimeError
            If the motion stays out of the arms' reach after 8 reductions.
        """
        if not isinstance(params, dict) or params.get("kind") not in SKILL_KINDS:
            raise ValueError(f"params must be a skill dict with a 'kind' in {SKILL_KINDS}, got {params!r}")
        check_arm(params.get("guide"))
        rng = check_random_state(random_state)
        yaw = 0.03 * rng.standard_normal()
        seed_state = rng.bit_generator.state
        scale = 1.0
        for _ in range(9):
            rng.bit_generator.state = seed_state
            t, poses, alpha = self._hand_poses(params, rng, scale)
            Q, ok = {}, True
            for arm, T in poses.items():
                rise = T[:, 2, 3] - self.grasp[arm][2, 3]
                post = GRASP_POSTURE + np.outer(rise, _POSTURE_GAIN) + yaw * np.eye(7)[2]
                Q[arm], pe, re = self.arms.ik(arm, T, GRASP_POSTURE, posture=post, n_iter=30)
                ok &= bool(np.max(pe) < 5e-4 and np.max(re) < 5e-4)
            if ok:
                break
            scale *= 0.85
        else:
            raise RuntimeError(f"the skill {params!r} stays out of the iCub's reach")
        noisy = {a: Q[a] + self.noise_q * rng.standard_normal(Q[a].shape) for a in Q}
        truth = dict(params, follow_drawn=float(alpha), scale=float(scale),
                     T_right=self.arms.fk("right", Q["right"]), T_left=self.arms.fk("left", Q["left"]),
                     n_segments={"discrete": 1, "sequence": 2, "periodic": 1}[params["kind"]])
        return BimanualDemo(t, noisy["right"], noisy["left"], params.get("name", params["kind"]), truth)

    def teach(self, params: dict, n_demos: int = 4, random_state=None) -> list:
        """``n_demos`` demonstrations of one skill (independent draws of the variability)."""
        n_demos = check_int(n_demos, "n_demos", minimum=1, maximum=1000)
        rng = check_random_state(random_state)
        return [self.demonstrate(params, rng) for _ in range(n_demos)]
