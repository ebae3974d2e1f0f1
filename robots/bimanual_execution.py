"""Bi-manual skills with a stick: the separated and holistic architectures, the sequencer, the checks.

The execution phase of :mod:`robots.bimanual` (whose docstring describes the four levels):
:class:`SeparatedArchitecture` (task expansion, then each arm's learned redundancy resolution,
closed by damped-least-squares steps on the kinematic model), :class:`HolisticArchitecture` (one
learned map from the modulated g to both arms' joints), :class:`Sequencer` (skills one after
another under modulation signals: filtered modulation, speed gates, pose blending at switches),
:func:`evaluate_execution` (the kinematic check of the tool constraint along the executed
motion, the guide's error, joint limits, velocity jumps) and :func:`simulate_in_plant` (the
executed motion tracked on the Drake iCub).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from probmp.validation import check_array, check_int, check_positive
from robots.bimanual import Modulation, RedundancyResolution, Skill, analyse
from robots.dual_arm import ARMS, DualArm, Stick, check_arms

__all__ = ["SeparatedArchitecture", "HolisticArchitecture", "Execution", "Sequencer", "blend_poses",
           "evaluate_execution", "simulate_in_plant"]


# ------------------------------------------------------------ architectures
class SeparatedArchitecture:
    """Task expansion, then each arm's learned redundancy resolution (closed by DLS steps).

    Parameters
    ----------
    arms : robots.dual_arm.DualArm
    redundancy : RedundancyResolution
    refine_iter : int
        DLS steps from the learned q̂(p), with q̂(p) as the null-space posture (0: the learned map
        alone, clipped into the limits).
    reach_tol : tuple (float, float)
        Largest position [m] and rotation [rad] error of a reachable hand pose.
    """

    name = "separated"

    def __init__(self, arms, redundancy, refine_iter: int = 30, reach_tol=(2e-3, 2e-2)):
        check_arms(arms)
        if not isinstance(redundancy, RedundancyResolution):
            raise TypeError(f"redundancy must be a RedundancyResolution (learn_redundancy), got "
                            f"{type(redundancy).__name__}")
        self.arms, self.redundancy = arms, redundancy
        self.refine_iter = check_int(refine_iter, "refine_iter", minimum=0, maximum=100_000)
        tol = check_array(reach_tol, "reach_tol", shape=(2,))
        if np.any(tol <= 0):
            raise ValueError(f"reach_tol must be two positive tolerances, got {reach_tol!r}")
        self.reach_tol = (float(tol[0]), float(tol[1]))

    def joints(self, skill, xi, modulation, check_reach: bool = True, blend=None):
        """Joint trajectories for skill states ξ (n, 3) under modulation rows (n, 6).

        ``blend`` = (T_from, b): hand poses (dict arm -> (4, 4)) where the previous skill left the
        hands and weights b (n,) ∈ [0, 1] of this skill's poses: the guiding hand's pose and the
        other hand's pose relative to it blend separately (:func:`blend_poses`), so the hands'
        relative pose — the stick — moves only between the two skills' (nearly equal) grips.

        Returns
        -------
        Q : dict arm -> (n, 7)
            Commanded joints (within the limits).
        raw : dict arm -> (n, 7)
            The learned map's output before refinement and clipping.
        T_cmd : dict arm -> (n, 4, 4)
            The commanded hand poses.
        g : ndarray (n, 3)
            The modulated guide positions.
        commanded : dict arm -> (n, 7)
            The joints the architecture commands before the controller's clipping into the limits
            (the DLS output, within the limits by construction; without DLS steps, the learned
            map's output).

        Raises
        ------
        ValueError
            When ``check_reach`` and a commanded hand pose is out of the arms' reach.
        """
        T_cmd, g = skill.expand(xi, modulation)
        if blend is not None:
            T_cmd = _blend_rigid(blend[0], T_cmd, skill.guide, blend[1])
        Q, raw = {}, {}
        for arm in ARMS:
            raw[arm] = self.redundancy.predict(arm, T_cmd[arm])
            q0 = np.clip(raw[arm], self.arms.lower[arm], self.arms.upper[arm])
            if self.refine_iter > 0:
                Q[arm], pe, re = self.arms.ik(arm, T_cmd[arm], q0, posture=q0, n_iter=self.refine_iter)
                bad = (pe > self.reach_tol[0]) | (re > self.reach_tol[1])
                if check_reach and np.any(bad):
                    i = int(np.argmax(pe))
                    raise ValueError(f"placement outside the reachable space: the {arm} hand misses "
                                     f"{int(bad.sum())} of {len(bad)} commanded poses (worst {pe[i] * 1e3:.1f} mm, "
                                     f"{np.degrees(re[i]):.1f} deg at g = {np.round(g[i], 3)})")
            else:
                Q[arm] = q0
        return Q, raw, T_cmd, g, (Q if self.refine_iter > 0 else raw)


class HolisticArchitecture:
    """One ELM from the modulated guide position g straight to both arms' joints (q_r, q_l).

    Build with :meth:`learn`. Its output is clipped into the joint limits; ``raw`` keeps the
    unclipped output for counting joint-limit violations.
    """

    name = "holistic"

    def __init__(self, arms, maps):
        check_arms(arms)
        if not isinstance(maps, dict) or not maps:
            raise TypeError("maps must be a non-empty dict skill name -> fitted regressor")
        self.arms, self.maps = arms, maps

    @classmethod
    def learn(cls, skills_demos: dict, arms, n_hidden: int = 150, random_state=0):
        """One ELM per skill from the same demonstrations (dict skill name -> list of demos)."""
        from probmp.regression.elm import ELM

        if not isinstance(skills_demos, dict) or not skills_demos:
            raise ValueError("skills_demos must be a non-empty dict skill name -> list of demonstrations")
        maps = {}
        for name, demos in skills_demos.items():
            an = [analyse(d, arms) for d in demos]
            X = np.concatenate([a.T[a.guide][:, :3, 3] for a in an])
            Y = np.concatenate([np.concatenate([d.q_right, d.q_left], axis=1) for d in demos])
            maps[name] = ELM(n_hidden=n_hidden, random_state=random_state).fit(X, Y)
        return cls(arms, maps)

    def joints(self, skill, xi, modulation, check_reach: bool = True, blend=None):
        """As :meth:`SeparatedArchitecture.joints` (no reach check: the map has no task target);
        ``commanded`` is the map's unclipped output."""
        T_cmd, g = skill.expand(xi, modulation)
        if blend is not None:
            T_cmd = _blend_rigid(blend[0], T_cmd, skill.guide, blend[1])
        out = self.maps[skill.name].predict(g)
        raw = {"right": out[:, :7], "left": out[:, 7:]}
        Q = {a: np.clip(raw[a], self.arms.lower[a], self.arms.upper[a]) for a in ARMS}
        return Q, raw, T_cmd, g, raw


# --------------------------------------------------------------- execution
@dataclass
class Execution:
    """An executed sequence of skills.

    Attributes
    ----------
    t : ndarray (n,)
    xi : ndarray (n, 3)
        Skill states.
    modulation : ndarray (n, 6)
        Filtered modulation rows (:meth:`Modulation.vector`).
    item : ndarray (n,) of int
        Index of the running sequence item.
    Q, raw, commanded, T_cmd : dict arm -> arrays
        Executed joints (clipped into the limits), the learned map's output, the architecture's
        command before clipping, the commanded hand poses.
    g : ndarray (n, 3)
        Commanded (modulated) guide positions.
    guide : ndarray (n,) of str
    switches : list of float
        Times at which an item or a segment began.
    """

    t: np.ndarray
    xi: np.ndarray
    modulation: np.ndarray
    item: np.ndarray
    Q: dict
    raw: dict
    commanded: dict
    T_cmd: dict
    g: np.ndarray
    guide: np.ndarray
    switches: list


def blend_poses(T_from, T_to, b):
    """Poses from T_from (4, 4) towards T_to (n, 4, 4) with weights b (n,) of T_to.

    T = T_to · Exp((1 − b) Log(T_to⁻¹ T_from)) on the rotation (rotation vector) and the position
    (linear): b = 1 gives T_to, b = 0 gives T_from.
    """
    T_to = check_array(T_to, "T_to", ndim=3)
    T_from = check_array(T_from, "T_from", shape=(4, 4))
    if T_to.shape[1:] != (4, 4):
        raise ValueError(f"T_to must have shape (n, 4, 4), got {T_to.shape}")
    b = np.clip(check_array(b, "b", shape=(len(T_to),)), 0.0, 1.0)
    rel = np.linalg.solve(T_to, np.broadcast_to(T_from, T_to.shape))
    rv = Rotation.from_matrix(rel[:, :3, :3]).as_rotvec() * (1.0 - b)[:, None]
    T = T_to.copy()
    T[:, :3, :3] = T_to[:, :3, :3] @ Rotation.from_rotvec(rv).as_matrix()
    T[:, :3, 3] = b[:, None] * T_to[:, :3, 3] + (1.0 - b)[:, None] * np.asarray(T_from)[:3, 3]
    return T


def _blend_rigid(T_from, T_cmd, guide, b):
    """Blend the guiding hand's poses and the other hand's pose relative to it (:func:`blend_poses`)."""
    other = "left" if guide == "right" else "right"
    T_g = blend_poses(T_from[guide], T_cmd[guide], b)
    rel = blend_poses(np.linalg.solve(T_from[guide], T_from[other]), np.linalg.solve(T_cmd[guide], T_cmd[other]), b)
    return {guide: T_g, other: T_g @ rel}


def _gate(t, ramp):
    tau = np.clip(t / ramp, 0.0, 1.0)
    return tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)


class Sequencer:
    """The sequencer layer: runs skills one after another under modulation signals.

    Parameters
    ----------
    skills : dict name -> Skill
    dt : float
        Control period [s].
    ramp : float
        Length of the speed gates at starts and stops [s].
    tau_mod : float
        Time constant of the critically damped filter of the modulation signals [s].
    tol : float
        A discrete motion ends within this distance of its target [m] (in skill coordinates).
    n_cycles : float
        Cycles of a periodic skill before it stops (unless a signal stops it earlier).
    """

    def __init__(self, skills: dict, dt: float = 0.02, ramp: float = 0.4, tau_mod: float = 0.25,
                 tol: float = 1.5e-3, n_cycles: float = 3.0):
        if not isinstance(skills, dict) or not skills or not all(isinstance(s, Skill) for s in skills.values()):
            raise TypeError("skills must be a non-empty dict name -> Skill")
        self.skills = skills
        self.dt = check_positive(dt, "dt")
        self.ramp = check_positive(ramp, "ramp")
        self.tau_mod = check_positive(tau_mod, "tau_mod")
        self.tol = check_positive(tol, "tol")
        self.n_cycles = check_positive(n_cycles, "n_cycles")

    def _items(self, sequence):
        if not isinstance(sequence, (list, tuple)) or not sequence:
            raise ValueError("sequence must be a non-empty list of skill names or (name, Modulation) pairs")
        items = []
        for entry in sequence:
            name, mod = (entry, Modulation()) if isinstance(entry, str) else tuple(entry)
            if name not in self.skills:
                raise ValueError(f"unknown skill {name!r} in the sequence; known skills: {sorted(self.skills)}")
            if not isinstance(mod, Modulation):
                raise TypeError(f"the modulation of {name!r} must be a Modulation, got {type(mod).__name__}")
            items.append((name, mod))
        return items

    def run(self, sequence, architecture, signal=None, max_time: float = 60.0, check_reach: bool = True,
            filter_modulation: bool = True) -> Execution:
        """Run a sequence of skills and resolve it to joints.

        Parameters
        ----------
        sequence : list of str or (str, Modulation)
        architecture : SeparatedArchitecture or HolisticArchitecture
        signal : callable, optional
            ``signal(t, item_index) -> None | Modulation | "next"``, called every step: a new
            modulation for the running skill, or ``"next"`` to end it.
        max_time : float
        check_reach : bool
        filter_modulation : bool
            Filter the modulation signals (False: apply them at once — a jump, for comparison).

        Returns
        -------
        Execution
        """
        items = self._items(sequence)
        dt, ramp = self.dt, self.ramp
        w = 1.0 / self.tau_mod
        m = items[0][1].vector()
        m_dot = np.zeros(6)
        name, target_mod = items[0]
        skill = self.skills[name]
        xi = skill.start.copy()
        rows_t, rows_xi, rows_m, rows_item, switches = [], [], [], [], [0.0]
        starts = [None]             # per item: the hand poses the previous item ended with, and when
        t, k_item, k_seg, t_seg, stopping, t_stop, cycles, last_phase = 0.0, 0, 0, 0.0, False, 0.0, 0.0, None
        while True:
            rows_t.append(t), rows_xi.append(xi.copy()), rows_m.append(m.copy()), rows_item.append(k_item)
            if t >= max_time:
                break
            if signal is not None:
                s = signal(t, k_item)
                if isinstance(s, Modulation):
                    target_mod = s
                elif s == "next" and not stopping:
                    stopping, t_stop = True, t
            # modulation filter (critically damped, second order)
            if filter_modulation:
                m_ddot = w * w * (target_mod.vector() - m) - 2 * w * m_dot
                m = m + dt * m_dot
                m_dot = m_dot + dt * m_ddot
            else:
                m = target_mod.vector()
            prim = skill.primitives[k_seg]
            gate = _gate(t - t_seg, ramp) * (1.0 - _gate(t - t_stop, ramp) if stopping else 1.0)
            k = gate * m[0]
            f = prim.predict
            x = xi[None]
            k1 = f(x)
            k2 = f(x + 0.5 * dt * k * k1)
            k3 = f(x + 0.5 * dt * k * k2)
            k4 = f(x + dt * k * k3)
            xi = xi + dt * k * (k1 + 2 * k2 + 2 * k3 + k4)[0] / 6.0
            t += dt
            done = False
            if skill.periodic:
                ph = float(prim.phase(xi)[0])
                if last_phase is not None:
                    cycles += ((ph - last_phase + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi)
                last_phase = ph
                # the stop gate turns half a ramp's worth of phase more: begin it early so that the
                # skill comes to rest where it started (a following skill starts from there)
                if cycles >= self.n_cycles - 0.5 * ramp * m[0] / prim.period_ and not stopping:
                    stopping, t_stop = True, t
                done = stopping and t - t_stop >= ramp
            else:
                seg_done = np.linalg.norm(xi - prim.attractor()) <= self.tol or stopping and t - t_stop >= ramp
                if seg_done and k_seg + 1 < len(skill.primitives) and not stopping:
                    k_seg, t_seg = k_seg + 1, t
                    switches.append(t)
                elif seg_done:
                    done = True
            if done:
                if k_item + 1 == len(items):
                    rows_t.append(t), rows_xi.append(xi.copy()), rows_m.append(m.copy()), rows_item.append(k_item)
                    break
                # next item: start from the grasp point of the next skill's guiding hand, where the
                # current skill holds it, re-expressed in the next skill's coordinates
                hands, _ = skill.expand(xi[None], m[None])
                starts.append(({a: T[0] for a, T in hands.items()}, t))
                k_item += 1
                name, target_mod = items[k_item]
                skill = self.skills[name]
                xi = skill.unmodulate(hands[skill.guide][0, :3, 3], m)
                k_seg, t_seg, stopping, cycles, last_phase = 0, t, False, 0.0, None
                switches.append(t)
        T = np.array(rows_t)
        XI = np.array(rows_xi)
        M = np.array(rows_m)
        ITEM = np.array(rows_item)
        Q = {a: np.zeros((len(T), 7)) for a in ARMS}
        raw = {a: np.zeros((len(T), 7)) for a in ARMS}
        cmd = {a: np.zeros((len(T), 7)) for a in ARMS}
        T_cmd = {a: np.zeros((len(T), 4, 4)) for a in ARMS}
        G = np.zeros((len(T), 3))
        guide = np.empty(len(T), dtype=object)
        for k in range(len(items)):
            sel = ITEM == k
            sk = self.skills[items[k][0]]
            blend = None
            if starts[k] is not None:
                blend = (starts[k][0], _gate(T[sel] - starts[k][1], ramp))
            q, r, tc, g, c = architecture.joints(sk, XI[sel], M[sel], check_reach=check_reach, blend=blend)
            for a in ARMS:
                Q[a][sel], raw[a][sel], T_cmd[a][sel], cmd[a][sel] = q[a], r[a], tc[a], c[a]
            G[sel] = g
            guide[sel] = sk.guide
        return Execution(T, XI, M, ITEM, Q, raw, cmd, T_cmd, G, guide, switches)


def evaluate_execution(execution: Execution, arms: DualArm, stick: Stick) -> dict:
    """Tool-constraint, guide and joint-limit numbers of an executed motion (kinematic check).

    Returns
    -------
    dict
        ``tool_error_mm`` (n,) distance errors, ``tool_angle_deg`` (n,), ``guide_error_mm`` (n,) —
        the guiding hand's executed position against the modulated skill —,
        ``joint_limit_violations`` (joint values of the architecture's command outside the limits),
        ``learned_map_violations`` (of the learned map's output), ``max_velocity_jump``
        (largest change of a joint velocity between consecutive control steps [rad/s]) and
        ``max_joint_velocity`` [rad/s].
    """
    if not isinstance(execution, Execution):
        raise TypeError(f"execution must be an Execution (Sequencer.run), got {type(execution).__name__}")
    check_arms(arms)
    if not isinstance(stick, Stick):
        raise TypeError(f"stick must be a robots.dual_arm.Stick, got {type(stick).__name__}")
    T = {a: arms.fk(a, execution.Q[a]) for a in ARMS}
    dist, ang = stick.errors(T["right"], T["left"])
    p_guide = np.where((execution.guide == "right")[:, None], T["right"][:, :3, 3], T["left"][:, :3, 3])
    dt = float(np.mean(np.diff(execution.t)))
    qd = np.concatenate([np.diff(execution.Q[a], axis=0) / dt for a in ARMS], axis=1)
    return {"tool_error_mm": dist * 1e3, "tool_angle_deg": np.degrees(ang),
            "guide_error_mm": np.linalg.norm(p_guide - execution.g, axis=1) * 1e3,
            "joint_limit_violations": int(sum(arms.limit_violations(a, execution.commanded[a]) for a in ARMS)),
            "learned_map_violations": int(sum(arms.limit_violations(a, execution.raw[a]) for a in ARMS)),
            "max_velocity_jump": float(np.max(np.abs(np.diff(qd, axis=0)))) if len(qd) > 1 else 0.0,
            "max_joint_velocity": float(np.max(np.abs(qd))) if len(qd) else 0.0}


def simulate_in_plant(execution: Execution, arms: DualArm, dt: float = 1e-3, kp: float = 400.0):
    """Track the executed joint motion on the Drake iCub (discrete plant at 1/dt Hz).

    The commanded joints of both arms (torso and head at ``robot.home``) become a C²-continuous
    cubic spline of [q_d, q̇_d]; inverse dynamics with kp, kd = 2√kp
    (:func:`robots.sim.add_inverse_dynamics`) drives the plant. The stick's mass is not modelled:
    its constraint is checked on the simulated motion (:func:`evaluate_execution` on the
    result).

    Returns
    -------
    Execution
        A copy of ``execution`` with ``Q`` replaced by the plant's joint angles at its sample times.
    """
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from robots.sim import add_inverse_dynamics

    if not isinstance(execution, Execution):
        raise TypeError(f"execution must be an Execution, got {type(execution).__name__}")
    check_positive(dt, "dt")
    check_positive(kp, "kp")
    check_arms(arms)
    robot = arms.robot
    n = robot.n_q
    Qf = np.tile(arms.base, (len(execution.t), 1))
    for a in ARMS:
        Qf[:, arms.index[a]] = execution.Q[a]
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(execution.t, Qf.T, np.zeros((n, 1)),
                                                                     np.zeros((n, 1)))
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    robot.add_to_plant(plant)
    plant.Finalize()
    src = builder.AddSystem(TrajectorySource(traj, output_derivative_order=1))
    tau = add_inverse_dynamics(builder, robot, kp, 2.0 * np.sqrt(kp), plant.get_state_output_port(),
                               src.get_output_port())
    builder.Connect(tau, plant.get_actuation_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, dt)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), Qf[0])
    sim.AdvanceTo(float(execution.t[-1]))
    data = log.FindLog(ctx)
    times, X = data.sample_times(), data.data()[:n].T
    Qs = np.stack([np.interp(execution.t, times, X[:, j]) for j in range(n)], axis=1)
    return replace(execution, Q={a: Qs[:, arms.index[a]] for a in ARMS})
