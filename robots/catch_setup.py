"""Assembling a catching system, sample throws for it, the catchability reference and a snapshot.

:func:`build_system` fits every learned part of the loop of :mod:`robots.catching` for one
robot and object (reachable and graspable spaces, planner, flight models, coupled DS, hand) and
chooses its start posture (:func:`ready_posture`); :func:`ground_truth_catchable` is the IK
reference the benchmark measures catchability by; :func:`demo_throw` picks the throw of the
figures and the notebook; :func:`draw_catch` draws one catch.
"""

from __future__ import annotations

import numpy as np

from ds.cds import CoupledDS
from ds.flight import FlightDynamics
from probmp.validation import check_float, check_int
from robots.catch_judge import object_poses
from robots.catch_settings import CatchOutcome, CatchSettings
from robots.catching import CatchingSystem
from robots.hand import OBJECT_WIDTH
from robots.throws import MocapSensor, Throw

__all__ = ["build_system", "ready_posture", "ground_truth_catchable", "demo_throw", "draw_catch"]

#: (robot name) -> the babbled chain of its reachable space
_CHAIN = {"icub": "right_arm_torso", "kuka_lwr4": "arm"}


def build_system(robot_name: str, obj: str, quick: bool = True, settings: CatchSettings | None = None,
                 with_ik: bool = False, random_state: int = 0):
    """Fit every learned part of the loop for one robot and object and assemble the system.

    The reachable space (motor babbling of the arm, with the torso for the iCub), the object's
    graspable space and the planner (:mod:`robots.workspace`, :mod:`robots.catch_planner`); the
    learned (ESN) and ballistic flight models from mocap throws (:func:`robots.throws.make_dataset`:
    80 throws in quick mode, 160 otherwise); the coupled DS from simulated human reach-and-grasp
    demonstrations (:func:`ds.cds.reach_grasp_demonstrations`); the hand of :mod:`robots.hand`.

    The flight model's training throws (measured):

    * with 20 in quick mode the learned model fitted with ``random_state`` 1 or 2 predicted the bottle's
      position at 0.75 s from the frame at 0.2 s 18–19 cm off (median over 15 held-out throws; up to
      1.5 m), 4–5 cm with 80 or 160 — the prediction, not the arm, was what failed most catches: on the
      LWR with the bottle, 30 throws, seed 1, 8/24 → 16/24 catchable throws caught, seed 0 21/24 → 22/24;
    * full settings, the iCub, 100 throws per tuning seed (hammer seeds 0, 1, racket seeds 0, 1), catchable
      throws caught: 23/30, 26/38, 24/31, 23/28 (96/127) with 160; 23/30, 23/38, 22/31, 19/28 (87/127) with
      320; 25/30, 26/38, 24/31, 21/28 (96/127) with 80 — not changed;
    * the ESN's orientation error from the true state at 0.2 s (the ab2 rollout at 0.01 s), 30 held-out
      throws, median (90th percentile) at +0.3 / +0.6 s: hammer 2.6° (4.0°) / 5.3° (13.2°) with 80,
      2.6° (5.9°) / 7.1° (15.1°) with 160, 3.7° (6.6°) / 9.7° (25.7°) with 240, 3.5° (6.1°) / 8.3° (21.7°)
      with 320; racket 2.0° / 4.7° with 80, 2.9° / 9.5° with 160, 3.0° / 8.3° with 240, 3.9° / 11.6° with
      320 (the bottle not measured). Beyond 80 throws the fit keeps a random 8000 of the 99 samples a throw
      (``FlightDynamics``' ``max_samples``): with all 15 840 of the 160 throws the hammer's error is 2.0°
      (3.4°) / 4.4° (12.0°), but the same tuning throws caught 26/30, 24/38, 23/31, 21/28 (94/127) — not
      changed.

    Parameters
    ----------
    robot_name : {"icub", "kuka_lwr4"}
    obj : str
    quick : bool
        Smaller babbling, fewer demonstrations and throws.
    settings : CatchSettings, optional
        Default: :class:`CatchSettings`'s defaults, with ``move_weight`` 10 on the LWR (the planner
        penalises catches far from the hand: the LWR with the bottle, catchable throws caught with 30
        throws seed 1 15/24 → 18/24, seed 0 22/24 → 22/24, with 20 (other throws) seed 1 11/17 → 10/17,
        seed 0 15/20 → 16/20: 63/85 → 66/85, a small gain) and 0 on the iCub (the hammer seed 1
        9/12 → 7/12 with 10, seed 0 9/16 → 9/16; the racket seed 1 9/11 → 9/11).
    with_ik : bool
        Also build the IK catch search (the ablation and the ground truth of catchability).
    random_state : int

    Returns
    -------
    system : CatchingSystem
    aim : (low (3,), high (3,), front (3,))
        The box the throws aim at (the middle of the front half of the babbled hand positions,
        ±25 % of their extent; front = the horizontal direction of the hand at home) and the
        direction to the thrower.
    """
    from ds.cds import reach_grasp_demonstrations
    from robots.catch_planner import CatchPlanner
    from robots.hand import hand_for
    from robots.ik_catch_search import IKCatchSearch
    from robots.plant import load
    from robots.throws import make_dataset
    from robots.workspace import GraspableSpace, ReachableSpace, babble, grasp_demonstrations

    if robot_name not in _CHAIN:
        raise ValueError(f"robot_name must be one of {sorted(_CHAIN)}, got {robot_name!r}")
    if obj not in OBJECT_WIDTH:
        raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
    robot = load(robot_name)
    chain = _CHAIN[robot_name]
    n_babble = 5000 if quick else 20000
    reach = ReachableSpace(robot_name, chain, n_components=10, n_samples=n_babble, keep=0.85,
                           random_state=random_state).fit()
    grasp = GraspableSpace(obj, n_components=12, n_demos=1500 if quick else 3000, keep=0.95,
                           random_state=random_state).fit()
    planner = CatchPlanner(reach, grasp)
    _, meas = make_dataset(obj, 80 if quick else 160, sensor=MocapSensor(rate=100.0), random_state=random_state)
    flight = {"learned": FlightDynamics("esn", random_state=random_state).fit(meas),
              "ballistic": FlightDynamics("ballistic").fit(meas)}
    H, F = reach_grasp_demonstrations(8, random_state=random_state)
    cds = CoupledDS.from_demonstrations(H, F, 0.01, alpha=20.0, beta=1.0, random_state=random_state)
    Qb, Xb = babble(robot, chain, 3000 if quick else 8000, random_state=random_state + 3)
    ik = None
    if with_ik:
        ik = IKCatchSearch(robot, grasp_demonstrations(obj, 4, random_state=random_state + 1), Qb, Xb,
                           reach_positions=Xb[:, :3, 3], restarts=1, max_iter=50)
    home = robot.fk(robot.home)[:3, 3]
    front = np.array([home[0], home[1], 0.0])
    front /= np.linalg.norm(front)
    P = Xb[:, :3, 3]
    P = P[P @ front >= np.quantile(P @ front, 0.5)]      # the front half of the workspace
    c, h = 0.5 * (P.min(0) + P.max(0)), 0.25 * (P.max(0) - P.min(0))
    if settings is None:
        settings = CatchSettings(move_weight=10.0 if robot_name == "kuka_lwr4" else 0.0)
    system = CatchingSystem(robot, obj, planner, flight, cds, hand_for(robot_name), settings, ik)
    aim = (c - h, c + h, front)
    rest = ready_posture(system, aim, n_throws=24 if quick else 60, random_state=random_state + 11)
    return system.with_rest(rest), aim


def ready_posture(system: CatchingSystem, aim, n_throws: int = 40, n_iter: int = 3, random_state=None) -> np.ndarray:
    """A start (and safe) posture suited to the throws: the hand at the median catch position, in the
    orientation nearest to all catch orientations.

    ``n_throws`` sample throws at the aim box (:func:`robots.throws.throws_toward`, their own
    seed, never the benchmark's), planned on their true flights (``now`` = 0.1 s); each catchable
    one gives a catch pose, and its equivalent grasps (:meth:`robots.catch_choice.CatchChoice.choose_grasp`, with the
    object's velocity at the catch: the palm facing it, as the loop chooses) are
    re-chosen for the current mean orientation ``n_iter`` times (the chordal mean: the rotation
    nearest to the sum of the catch rotations, by SVD). The posture is the damped-least-squares IK
    of that pose farthest from the joint limits (the least margin, as a fraction of each range, of the
    joints that move the hand): the solutions from home, from the middle of the joint ranges and from
    20 random starts (seed 0), with the middle of the ranges as the null-space posture; the robot's
    home when no sample is catchable or no solution converges to 2 cm / 0.2 rad. The controller's
    null-space task pulls towards this posture (:func:`robots.sim.simulate`), which was IK from home
    with home as the posture before: the iCub's torso roll rested at 0.513 of its 0.52 rad limit.

    Parameters
    ----------
    system : CatchingSystem
    aim : (low (3,), high (3,), front (3,))
        As returned by :func:`build_system`.
    n_throws, n_iter : int
    random_state : None, int or Generator

    Returns
    -------
    ndarray (n_q,)
    """
    from robots.throws import throws_toward
    from robots.ik import solve

    if not isinstance(system, CatchingSystem):
        raise TypeError(f"system must be a CatchingSystem, got {type(system).__name__}")
    n_throws = check_int(n_throws, "n_throws", minimum=1, maximum=10_000)
    n_iter = check_int(n_iter, "n_iter", minimum=1, maximum=100)
    lo, hi, front = aim
    robot, s = system.robot, system.settings
    throws = throws_toward(system.obj, n_throws, lo, hi, front, rate=100.0, random_state=random_state)
    catches = []
    for th in throws:
        k = np.linspace(0, len(th.t) - 1, s.n_candidates).round().astype(int)
        plan = system.planner.plan(th.t[k], th.state[k], now=0.1, time_to_reach=s.time_to_reach)
        if plan.catchable:
            O = object_poses(th)[k[plan.index]]
            catches.append((O, np.linalg.solve(O, plan.hand_pose), th.state[k[plan.index], 7:10]))
    home = robot.home.copy()
    if not catches:
        return home
    R = robot.fk(home)[:3, :3]
    for _ in range(n_iter):
        W = np.array([O @ system.choice.choose_grasp(G, O, R, velocity=v) for O, G, v in catches])
        U, _, Vt = np.linalg.svd(W[:, :3, :3].sum(0))
        R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    target = np.eye(4)
    target[:3, :3], target[:3, 3] = R, np.median(W[:, :3, 3], axis=0)
    # the joints that move the hand: their posture attractor is the middle of their range, and of the IK
    # solutions from home, that middle and 20 random starts the one farthest from its joint limits is taken
    moving = np.linalg.norm(robot.jacobian(home), axis=0) > 1e-9
    span = robot.upper - robot.lower
    centre = np.where(moving, 0.5 * (robot.lower + robot.upper), home)
    rng = np.random.default_rng(0)
    starts = [home, centre] + [np.where(moving, robot.lower + rng.random(robot.n_q) * span, home) for _ in range(20)]
    best, best_margin = home, -np.inf
    for start in starts:
        q, info = solve(robot, target, q0=start, posture=centre, restarts=0, max_iter=300, return_info=True)
        margin = float(np.min((np.minimum(q - robot.lower, robot.upper - q) / span)[moving]))
        if info.pos_error <= 0.02 and info.rot_error <= 0.2 and margin > best_margin:
            best, best_margin = q, margin
    return best


def ground_truth_catchable(system: CatchingSystem, throw: Throw, ik_search, t_now: float = 0.1,
                           into_palm: bool = True) -> bool:
    """Whether a throw is catchable, decided on its **true** trajectory by the IK search.

    The :class:`robots.ik_catch_search.IKCatchSearch` at demonstrated grasps along the true
    flight from ``t_now + time_to_reach`` on (the reference the planner is measured against).
    With ``into_palm`` a catch the IK reaches counts only when the object, flying its true path
    towards a hand held still at that pose, does not come through the palm before the catch time
    (:meth:`robots.catch_judge.CatchJudge.palm_crossings`, the judge's own test of ``fingers_hit``): a grasp that
    the object can only reach from behind the palm is no catch for any controller, and the search
    goes on to the next grasp and time. ``into_palm=False`` is the IK search alone (the planner's
    reference of issue 16).
    """
    if not isinstance(system, CatchingSystem):
        raise TypeError(f"system must be a CatchingSystem, got {type(system).__name__}")
    if not isinstance(throw, Throw):
        raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
    t_now = check_float(t_now, "t_now", minimum=0.0)
    if not isinstance(into_palm, (bool, np.bool_)):
        raise TypeError(f"into_palm must be a bool, got {type(into_palm).__name__}")
    s = system.settings
    k = np.linspace(0, len(throw.t) - 1, s.n_candidates).round().astype(int)

    def comes_into_palm(T, hand_pose):
        n = int(np.searchsorted(throw.t, T, side="right"))
        return not system.judge.palm_crossings(throw, throw.t[:n], np.broadcast_to(hand_pose, (n, 4, 4))).any()

    return bool(ik_search.search(throw.t[k], throw.state[k], now=t_now, time_to_reach=s.time_to_reach,
                                 accept=comes_into_palm if into_palm else None).catchable)


def demo_throw(system: CatchingSystem, aim, n_tries: int = 8, random_state: int = 0) -> Throw:
    """The first of ``n_tries`` throws at the aim box whose true flight the planner calls catchable
    (the throws of the figures and the notebook; the benchmark takes every throw)."""
    from robots.throws import throws_toward

    n_tries = check_int(n_tries, "n_tries", minimum=1, maximum=10_000)
    if not isinstance(system, CatchingSystem):
        raise TypeError(f"system must be a CatchingSystem, got {type(system).__name__}")
    lo, hi, front = aim
    throws = throws_toward(system.obj, n_tries, lo, hi, front, rate=1000.0, random_state=random_state)
    s = system.settings
    for th in throws:
        k = np.linspace(0, len(th.t) - 1, s.n_candidates).round().astype(int)
        if system.planner.plan(th.t[k], th.state[k], now=0.1, time_to_reach=s.time_to_reach).catchable:
            return th
    return throws[0]


def draw_catch(system: CatchingSystem, throw: Throw, outcome: CatchOutcome, ax=None, n_predicted: int = 3):
    """Snapshot of a catch on a 3-D axis: the robot at the closing step (or at T), the true and
    predicted object trajectories, the catch point and the hand's path.

    Parameters
    ----------
    system : CatchingSystem
    throw : Throw
    outcome : CatchOutcome
        Of ``system.run(throw)``.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
    n_predicted : int
        Predicted trajectories drawn (spread over the flight).

    Returns
    -------
    ax
    """
    if not isinstance(outcome, CatchOutcome):
        raise TypeError(f"outcome must be a CatchOutcome, got {type(outcome).__name__}")
    if not isinstance(system, CatchingSystem) or not isinstance(throw, Throw):
        raise TypeError("system and throw must be the CatchingSystem and the Throw of the outcome")
    import matplotlib.pyplot as plt

    from robots.render import draw

    if ax is None:
        ax = plt.figure().add_subplot(projection="3d")
    t = outcome.t
    k = int(np.searchsorted(t, outcome.close_time)) if np.isfinite(outcome.close_time) else \
        int(np.clip(np.searchsorted(t, outcome.plan_time), 0, len(t) - 1)) if np.isfinite(outcome.plan_time) else len(t) - 1
    k = min(k, len(outcome.q) - 1)
    draw(system.robot, outcome.q[k], ax=ax, alpha=0.9)
    P = throw.position
    end = min(len(P) - 1, int(round(t[k] / system.settings.dt)) + 60)
    ax.plot(*P[:end].T, color="k", lw=1.2, label="true flight (grasp point)")
    picks = np.linspace(0, len(outcome.predicted) - 1, min(n_predicted, len(outcome.predicted))).round().astype(int) \
        if outcome.predicted else []
    for j, i in enumerate(picks):
        tf, _, Pp = outcome.predicted[i]
        ax.plot(*Pp.T, ls="--", lw=1.0, color=plt.cm.viridis(j / max(1, len(picks) - 1)),
                label=f"predicted at t = {tf:.2f} s")
    ax.plot(*outcome.X[:k + 1, :3, 3].T, color="tab:red", lw=1.5, label="hand path")
    if len(outcome.targets):
        ax.scatter(*outcome.targets[-1, 1:], marker="*", s=120, color="tab:orange", label="catch point (last plan)")
    kk = min(int(round(t[k] / system.settings.dt)), len(P) - 1)
    ax.scatter(*P[kk], s=30, color="k")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    c = np.vstack([outcome.X[:k + 1, :3, 3], P[max(kk - 150, 0):kk + 1]])
    mid, half = 0.5 * (c.min(0) + c.max(0)), 0.5 * (c.max(0) - c.min(0)).max() + 0.1
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    return ax
