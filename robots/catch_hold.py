"""The contact-simulation check of a catch: do the closed fingers hold the object for 0.5 s?

Issue 17 goes beyond the report's geometric judging (:mod:`robots.catching`): after a
successful catch, a separate Drake :class:`~pydrake.multibody.plant.MultibodyPlant` with
contact (point contact, the discrete ``lagged`` SAP approximation, 1 ms) simulates

* the **object** as a free rigid body with its mass, centre of mass and inertia
  (:data:`robots.throws.OBJECTS`), released at its **tracked** state (the
  :class:`ds.flight.FlightTracker`'s estimate at the last sensor frame at least ``lead`` = 50 ms
  before the fingers closed: the object is then still 20–30 cm out, clear of the hand, so its
  whole entry between the closing fingers is simulated), under gravity; its collision shape is the
  grasped part only: a cylinder of the object's width (:data:`robots.hand.OBJECT_WIDTH`) along its
  axis over the grasp segment and 5 cm beyond (the hammer's head, the racket's frame and the
  bottle's neck are not modelled);
* the **hand** as the arm moved it, and compliant as the arm's controller makes it
  (:class:`ArmImpedance`): a palm body on a six-joint chain (three slides along the world's axes,
  then yaw, pitch and roll about the hand's axes at the release) whose implicit PD actuators, with
  the reference's acceleration as feed-forward, pull it to the hand's **recorded trajectory** of
  the closed-loop run (the loop's logged hand poses, held at the last one when the log ends), so
  that without the object the hand moves as it did in the loop. Why compliant, and neither the
  recorded motion imposed nor a velocity-matched hand: in the loop the hand reaches the catch
  nearly at rest (``match_speed`` 0: 0.03–0.2 m/s) and the object comes in at 5–6 m/s, so the
  arm takes the impact, and what it does then is set by its controller. The loop's arm is driven
  by inverse dynamics, τ = M(q)(k_p e + k_d ė) + C − τ_g, which does not know the object, so a
  force F at the hand accelerates it by J M⁻¹ Jᵀ F on top of its unloaded motion — to first order
  a body of mass Λ = 1/(uᵀ J_v M⁻¹ J_vᵀ u) (u the impact direction) held to that motion by a
  spring Λ k_p and a damper Λ k_d, gravity compensated, with the force the joints' effort limits
  allow. An imposed motion (an infinitely stiff arm) overstates the impact, a velocity-matched
  hand is a motion the loop did not make (the loop's ``match_speed`` setting does that, in the
  loop); the previous version of this check fixed the hand 10 ms before the closure (hold rates
  0.03 / 0.20 / 0.45, most objects already inside the fingers at the release);
* the **fingers**: a palm box whose face lies 3 mm behind the object's surface at the
  demonstrated grasp distance, and capsule fingers hinged on the palm's two long edges (parallel
  to the object's axis), closing towards each other — for the iCub's hand the index and middle
  fingers on one side and the thumb on the other, for the Barrett-like hand of the LWR two fingers
  and the thumb. Each finger joint is a PD-controlled actuator (Drake's implicit PD of the SAP
  solver) with an effort limit. Up to the closing step the fingers follow the loop's closure c(t)
  with their **tips** a(c) apart (:meth:`robots.hand.Hand.aperture`, the thumb–finger distance of
  the loop's aperture model), so an object narrower than a(c) passes between them into the hand;
  then they close on at the hand's ``max_rate``, their angle going linearly from there to the
  angle at which their lines meet on the object's axis (:func:`finger_angle` of aperture 0) when
  the closure reaches 1, and squeeze the object with their effort limit when it blocks them. (The
  previous mapping, the fingers' lines touching a cylinder of diameter a(c) on the axis, put the
  7 cm fingertips of the iCub 3.4 cm apart already at the loop's start closure 0.3: an object
  coming into the palm hit the tips.)

Dimensions, gains, effort limits and friction of the fingers are **estimated**
(:data:`HOLD_FINGERS`), not measured; the arm's impedance is computed from the robot's model at
the catch posture (:meth:`ArmImpedance.of_robot`). The grasp **holds** when, over the
``duration`` after the closing step, the object's grasp segment stays within the fingers' reach
(``finger_length``) of the palm's grasp point at every step, and at the end it moves at under
0.1 m/s relative to the palm (it neither slid out nor fell nor bounced off).

The module is longer than the usual 500 lines: the contact model of the check (the object, the
compliant hand and the fingers, with their estimated settings and why) is one concept, and most
of its length is that documentation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_float, check_positive
from robots.hand import OBJECT_WIDTH, Hand

__all__ = ["HoldSettings", "HOLD_FINGERS", "ArmImpedance", "HoldResult", "finger_angle", "grasp_holds", "palm_box",
           "grasp_geometry", "catch_holds"]


@dataclass(frozen=True)
class HoldSettings:
    """Estimated finger layout and actuation of a hand in the contact check.

    Parameters
    ----------
    finger_x : tuple of float
        Positions along the object's axis (the hand's x) of the fingers on the +y edge [m].
    thumb_x : tuple of float
        Those of the thumb(s) on the −y edge [m].
    radius : float
        Capsule radius of a finger [m].
    palm_length : float
        Palm extent along the hand's x [m].
    effort : float
        Effort limit of one finger joint [N m].
    kp, kd : float
        PD gains of a finger joint [N m/rad], [N m s/rad].
    friction : float
        Coulomb friction coefficient of fingers, palm and object.
    """

    finger_x: tuple
    thumb_x: tuple
    radius: float
    palm_length: float
    effort: float
    kp: float
    kd: float
    friction: float

    def __post_init__(self):
        for name in ("finger_x", "thumb_x"):
            check_array(getattr(self, name), name, ndim=1)
        for name in ("radius", "palm_length", "effort", "kp", "friction"):
            check_positive(getattr(self, name), name)
        check_positive(self.kd, "kd", strict=False)


#: The estimated finger layouts (robot name -> HoldSettings).
HOLD_FINGERS = {
    "icub_hand": HoldSettings((-0.02, 0.02), (0.0,), 0.007, 0.07, 1.5, 15.0, 0.05, 0.9),
    "bh_three_finger": HoldSettings((-0.025, 0.025), (0.0,), 0.01, 0.08, 3.0, 30.0, 0.1, 0.9),
}


@dataclass(frozen=True)
class ArmImpedance:
    """The arm behind the hand, as an object hitting the hand feels it (module docstring).

    Parameters
    ----------
    mass : float
        Effective mass of the hand along the impact [kg].
    inertia : float
        Effective rotational inertia of the hand [kg m²].
    kp, kd : float
        The controller's tracking gains per unit inertia [1/s²], [1/s]: stiffness ``mass`` × kp
        [N/m], damping ``mass`` × kd [N s/m] (and ``inertia`` × kp, × kd about the axes).
    force : tuple of 3 float
        Force limits along the world's x, y, z [N].
    torque : tuple of 3 float
        Torque limits about the hand's z, y, x at the release [N m].
    """

    mass: float
    inertia: float
    kp: float
    kd: float
    force: tuple
    torque: tuple

    def __post_init__(self):
        for name in ("mass", "inertia", "kp"):
            check_positive(getattr(self, name), name)
        check_positive(self.kd, "kd", strict=False)
        for name in ("force", "torque"):
            v = check_array(getattr(self, name), name, shape=(3,))
            if np.any(v <= 0):
                raise ValueError(f"{name} must be positive, got {v}")

    @classmethod
    def of_robot(cls, robot, q, kp: float, kd: float | None = None, direction=None) -> "ArmImpedance":
        """The impedance of a robot's hand frame at posture ``q`` under the loop's inverse-dynamics
        tracking (:func:`robots.sim.simulate`, kd default 2√kp).

        With the Jacobian J = [J_ω; J_v] of the hand frame and the mass matrix M: mass
        1/(uᵀ J_v M⁻¹ J_vᵀ u) along the unit ``direction`` u (3/trace(J_v M⁻¹ J_vᵀ) without one),
        inertia 3/trace(J_ω M⁻¹ J_ωᵀ); the force limit along world axis i is the least
        τ_max,j / |J_v,ij| over the joints j, the torque limits likewise with J_ω in the hand frame
        (static estimates: the torques of gravity and of the motion are not subtracted).

        Parameters
        ----------
        robot : robots.plant.Robot
        q : array_like (n_q,)
        kp : float
        kd : float, optional
        direction : array_like (3,), optional

        Returns
        -------
        ArmImpedance
        """
        q = robot.check_q(q, single=True)
        kp = check_positive(kp, "kp")
        kd = 2.0 * math.sqrt(kp) if kd is None else check_positive(kd, "kd", strict=False)
        J, X = robot.jacobian(q, return_pose=True)
        A = J @ np.linalg.solve(robot.mass_matrix(q), J.T)
        if direction is None:
            mass = 3.0 / np.trace(A[3:, 3:])
        else:
            u = check_array(direction, "direction", shape=(3,))
            n = float(np.linalg.norm(u))
            if n == 0.0:
                raise ValueError("direction must be nonzero")
            u = u / n
            mass = 1.0 / float(u @ A[3:, 3:] @ u)
        effort = np.asarray(robot.effort_limits, float)

        def limits(Jr):
            with np.errstate(divide="ignore"):
                return tuple(float(np.min(effort / np.abs(row))) for row in Jr)

        Jw_hand = X[:3, :3].T @ J[:3]
        return cls(float(mass), float(3.0 / np.trace(A[:3, :3])), kp, kd, limits(J[3:]), limits(Jw_hand[::-1]))


@dataclass
class HoldResult:
    """Outcome of the contact check.

    Attributes
    ----------
    held : bool
    t : ndarray (n,)
        Times from the release [s].
    gap : ndarray (n,)
        Distance of the palm's grasp point to the object's grasp segment [m].
    speed : ndarray (n,)
        The speed of the object's grasp point relative to the palm [m/s].
    penetration : float
        The deepest overlap of the object with the fingers or the palm at the release [m] (0: the
        object was free of the hand).
    hand_shift : float
        The largest distance of the palm's grasp point from where the recorded motion puts it [m]
        (how far the object pushed the compliant hand; 0 for a fixed hand).
    approach : ndarray (3,)
        The object's grasp-point velocity relative to the palm at the release, in the hand frame
        [m/s]: x along the palm's long edges (the grasp axis), y across the fingers (towards the
        +y fingers), z along the approach axis (negative: into the palm, through the fingers'
        opening).
    """

    held: bool
    t: np.ndarray
    gap: np.ndarray
    speed: np.ndarray
    penetration: float = 0.0
    hand_shift: float = 0.0
    approach: np.ndarray = None


def finger_angle(aperture, pivot_offset: float, axis_height: float, radius: float) -> np.ndarray:
    """The hinge angle at which a finger touches a cylinder of diameter ``aperture`` on the grasp axis.

    A finger hinged ``pivot_offset`` beside and ``axis_height`` below the axis, pointing along the
    approach at angle 0, is a line at distance h cos θ − d sin θ from the axis (h the offset, d the
    height): it touches the cylinder when that equals aperture/2 + the finger's radius, θ =
    arccos(C/ρ) − atan2(d, h) with ρ = √(h² + d²).

    Parameters
    ----------
    aperture : array_like
        [m], at least 0.
    pivot_offset, axis_height, radius : float
        [m]

    Returns
    -------
    ndarray
        [rad]
    """
    a = np.asarray(aperture, float)
    h, d = check_positive(pivot_offset, "pivot_offset"), check_positive(axis_height, "axis_height")
    radius = check_positive(radius, "radius")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError("aperture must be finite and >= 0")
    c = 0.5 * a + radius
    rho = math.hypot(h, d)
    if np.any(c > rho):
        raise ValueError(f"aperture must be at most {2 * (rho - radius):.3f} m for this finger, got {a.max():.3f}")
    return np.arccos(c / rho) - math.atan2(d, h)


def _segment_distance(p, s_lo, s_hi):
    """Distance of points p (n, 3) in the object frame to the axis segment z ∈ [s_lo, s_hi]."""
    z = np.clip(p[:, 2], s_lo, s_hi)
    return np.linalg.norm(p - np.column_stack([np.zeros((len(p), 2)), z]), axis=1)


def _hand_reference(H0, hand_motion):
    """The hand's reference as the chain's coordinates: times (n,), [x, y, z, yaw, pitch, roll] (n, 6) of
    the poses relative to the rotation R0 of ``H0`` (roll-pitch-yaw of R0ᵀ R, unwrapped), their rates and
    their second derivatives."""
    from pydrake.math import RollPitchYaw, RotationMatrix

    if hand_motion is None:
        times, poses = np.zeros(1), H0[None]
    else:
        times, poses = hand_motion
        times = check_array(times, "hand_motion times", ndim=1)
        poses = check_array(poses, "hand_motion poses", shape=(len(times), 4, 4))
        if len(times) > 1 and np.any(np.diff(times) <= 0):
            raise ValueError("hand_motion times must increase")
    R0 = H0[:3, :3]
    rpy = np.array([RollPitchYaw(RotationMatrix(R0.T @ P[:3, :3])).vector() for P in poses])
    s = np.column_stack([poses[:, :3, 3], np.unwrap(rpy[:, ::-1], axis=0)])
    v = np.gradient(s, times, axis=0) if len(times) > 1 else np.zeros_like(s)
    a = np.gradient(v, times, axis=0) if len(times) > 1 else np.zeros_like(s)
    return times, s, v, a


def grasp_holds(obj: str, hand: Hand, hand_pose, object_state, closure, grasp_distance: float,
                segment: tuple, duration: float = 0.5, close_after: float = 0.0, dt: float = 1e-3,
                hand_motion=None, arm: ArmImpedance | None = None) -> HoldResult:
    """Simulate the hand closing on the released object in Drake with contact (module docstring).

    Parameters
    ----------
    obj : str
        An object of :data:`robots.throws.OBJECTS` with a width in :data:`robots.hand.OBJECT_WIDTH`.
    hand : robots.hand.Hand
        Its ``name`` is a key of :data:`HOLD_FINGERS`.
    hand_pose : array_like (4, 4)
        The hand frame in the world (approach axis z) at the release.
    object_state : array_like (13,)
        The tracked flight state at the release: grasp point, unit quaternion (w, x, y, z,
        object → world), grasp-point velocity, angular velocity in the object frame.
    closure : callable
        c(t) ∈ [0, 1], the loop's finger closure at time t after the release (t ≤ ``close_after``).
    grasp_distance : float
        The palm's grasp point lies ``grasp_distance`` along the hand's z [m].
    segment : (float, float)
        The object's grasp segment along its z [m].
    duration : float
        Hold time after the closing step [s].
    close_after : float
        The closing step's time after the release [s].
    dt : float
        Plant step [s].
    hand_motion : (ndarray (n,), ndarray (n, 4, 4)), optional
        The hand's recorded poses and their times after the release (held at the last pose
        beyond); without it the reference stays at ``hand_pose``. Only with ``arm``.
    arm : ArmImpedance, optional
        The compliant arm that holds the hand on its reference; without it the hand is fixed
        at ``hand_pose`` (a rigid arm at rest).

    Returns
    -------
    HoldResult
    """
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.geometry import (AddContactMaterial, Box, Capsule, CollisionFilterDeclaration, Cylinder,
                                  GeometrySet, ProximityProperties)
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
    from pydrake.multibody.tree import (FixedOffsetFrame, PdControllerGains, PrismaticJoint, RevoluteJoint,
                                       RotationalInertia, SpatialInertia, UnitInertia)
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from robots.throws import OBJECTS

    if obj not in OBJECT_WIDTH or obj not in OBJECTS:
        raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
    if not isinstance(hand, Hand) or hand.name not in HOLD_FINGERS:
        raise ValueError(f"hand must be a robots.hand.Hand named one of {sorted(HOLD_FINGERS)}")
    H = check_array(hand_pose, "hand_pose", shape=(4, 4))
    x0 = check_array(object_state, "object_state", shape=(13,))
    if not callable(closure):
        raise TypeError("closure must be a callable c(t)")
    g = check_positive(grasp_distance, "grasp_distance")
    s_lo, s_hi = (float(v) for v in segment)
    duration = check_positive(duration, "duration")
    close_after = check_float(close_after, "close_after", minimum=0.0)
    dt = check_positive(dt, "dt")
    if arm is not None and not isinstance(arm, ArmImpedance):
        raise TypeError(f"arm must be an ArmImpedance or None, got {type(arm).__name__}")
    if arm is None and hand_motion is not None:
        raise ValueError("hand_motion needs an arm (a fixed hand does not move)")
    ref_t, ref_s, ref_v, ref_a = _hand_reference(H, hand_motion)
    spec, lay = OBJECTS[obj], HOLD_FINGERS[hand.name]
    r = 0.5 * OBJECT_WIDTH[obj]

    builder = DiagramBuilder()
    plant, scene = AddMultibodyPlant(MultibodyPlantConfig(time_step=dt, contact_model="point",
                                                          discrete_contact_approximation="lagged"), builder)
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(lay.friction, lay.friction), properties=props)
    world = plant.world_body()
    inst = plant.AddModelInstance("hand")   # gravity off: the arm's controller compensates the hand's weight

    # the palm: its face 3 mm behind the object's surface at the grasp distance
    (palm_x, palm_y, palm_z), z_centre = palm_box(obj, hand, g)
    z_face = z_centre + 0.5 * palm_z
    half_open = 0.5 * hand.aperture_open
    if arm is None:
        palm = plant.AddRigidBody("palm", inst, SpatialInertia.SolidBoxWithMass(0.1, lay.palm_length, 2.0 * half_open,
                                                                                  0.02))
        plant.WeldFrames(world.body_frame(), palm.body_frame(), RigidTransform(RotationMatrix(H[:3, :3]), H[:3, 3]))
    else:   # the chain: slides along the world's x, y, z, then yaw, pitch, roll about the hand's axes at the release
        palm = plant.AddRigidBody("palm", inst, SpatialInertia(arm.mass, np.zeros(3), UnitInertia.TriaxiallySymmetric(
            arm.inertia / arm.mass)))
        parent, chain = world.body_frame(), []
        axes = [(PrismaticJoint, np.eye(3)[i]) for i in range(3)] + [(RevoluteJoint, np.eye(3)[i]) for i in (2, 1, 0)]
        for i, (kind, axis) in enumerate(axes):
            child = palm if i == 5 else plant.AddRigidBody(f"link_{i}", inst, SpatialInertia.SolidSphereWithMass(1e-3, 0.01))
            chain.append(plant.AddJoint(kind(f"arm_{i}", parent, child.body_frame(), axis)))
            parent = child.body_frame() if i != 2 else plant.AddFrame(FixedOffsetFrame(
                "hand_release", child.body_frame(), RigidTransform(RotationMatrix(H[:3, :3]), np.zeros(3))))
    plant.RegisterCollisionGeometry(palm, RigidTransform([0.0, 0.0, z_centre]), Box(palm_x, palm_y, palm_z), "palm",
                                    props)

    # the fingers: capsules hinged on the palm's long edges, closing about ±x towards the axis
    m_f, L = 0.02, hand.finger_length
    I_f = UnitInertia.SolidCapsule(lay.radius, L, [0.0, 0.0, 1.0]).ShiftFromCenterOfMass([0.0, 0.0, -0.5 * L])
    joints = []
    pivot_y = half_open + lay.radius

    def angle(c):   # the closure's hinge angle: the opposing fingertips a(c) apart (module docstring)
        return math.asin(min(max((half_open - 0.5 * hand.aperture(c)) / L, 0.0), 1.0))

    closed = float(finger_angle(0.0, pivot_y, g - z_face, lay.radius))   # the fingers' lines meet on the axis
    for j, (x, side) in enumerate([(x, 1.0) for x in lay.finger_x] + [(x, -1.0) for x in lay.thumb_x]):
        body = plant.AddRigidBody(f"finger_{j}", inst, SpatialInertia(m_f, [0.0, 0.0, 0.5 * L], I_f))
        plant.RegisterCollisionGeometry(body, RigidTransform([0.0, 0.0, 0.5 * L]), Capsule(lay.radius, L),
                                        f"finger_{j}", props)
        frame = plant.AddFrame(FixedOffsetFrame(f"pivot_{j}", palm.body_frame(),
                                                RigidTransform([x, side * pivot_y, z_face])))
        joint = plant.AddJoint(RevoluteJoint(f"hinge_{j}", frame, body.body_frame(), [side, 0.0, 0.0], damping=0.01))
        joint.set_position_limits([-0.5], [closed + 0.3])
        act = plant.AddJointActuator(f"act_{j}", joint, lay.effort)
        act.set_controller_gains(PdControllerGains(p=lay.kp, d=lay.kd))
        joints.append(joint)
    if arm is not None:
        for i, joint in enumerate(chain):
            inertia, limit = (arm.mass, arm.force[i]) if i < 3 else (arm.inertia, arm.torque[i - 3])
            act = plant.AddJointActuator(f"arm_act_{i}", joint, limit)
            act.set_controller_gains(PdControllerGains(p=inertia * arm.kp, d=inertia * arm.kd))
    plant.set_gravity_enabled(inst, False)

    # the object: a free body at the grasp point, its centre of mass at −grasp_offset
    com = -np.asarray(spec.grasp_offset, float)
    I_com = spec.inertia
    inertia = SpatialInertia.MakeFromCentralInertia(spec.mass, com, RotationalInertia(
        I_com[0, 0], I_com[1, 1], I_com[2, 2], I_com[0, 1], I_com[0, 2], I_com[1, 2]))
    body = plant.AddRigidBody(obj, plant.AddModelInstance("object"), inertia)
    lo, hi = s_lo - 0.05, s_hi + 0.05
    plant.RegisterCollisionGeometry(body, RigidTransform([0.0, 0.0, 0.5 * (lo + hi)]), Cylinder(r, hi - lo),
                                    obj, props)
    plant.Finalize()
    hand_geometry = [gid for b in plant.GetBodyIndices(inst) for gid in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(hand_geometry)))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    q = x0[3:7] / np.linalg.norm(x0[3:7])
    R_WB = RotationMatrix(Quaternion(q))
    plant.SetFreeBodyPose(pctx, body, RigidTransform(R_WB, x0[:3]))
    plant.SetFreeBodySpatialVelocity(pctx, body, SpatialVelocity(w=R_WB.matrix() @ x0[10:13], v=x0[7:10]))
    c0 = float(np.clip(closure(0.0), 0.0, 1.0))
    for joint in joints:
        joint.set_angle(pctx, angle(c0))
    if arm is not None:
        for i, joint in enumerate(chain):
            (joint.set_translation if i < 3 else joint.set_angle)(pctx, ref_s[0, i])
            (joint.set_translation_rate if i < 3 else joint.set_angular_rate)(pctx, ref_v[0, i])
    actuation = plant.get_actuation_input_port()
    actuation.FixValue(pctx, np.zeros(plant.num_actuators()))
    feedforward = None if arm is None else np.array([arm.mass] * 3 + [arm.inertia] * 3)
    query = plant.get_geometry_query_input_port().Eval(pctx)
    depth = max([pair.depth for pair in query.ComputePointPairPenetration()], default=0.0)
    desired = plant.get_desired_state_input_port(inst)
    X_WP = plant.EvalBodyPoseInWorld(pctx, palm)
    V_palm = plant.EvalBodySpatialVelocityInWorld(pctx, palm).Shift(x0[:3] - X_WP.translation())
    approach = X_WP.rotation().matrix().T @ (x0[7:10] - V_palm.translational())

    def reference(t):   # the chain's desired coordinates, rates and accelerations at t (held at the last pose)
        if t >= ref_t[-1]:
            return ref_s[-1], np.zeros(6), np.zeros(6)
        return tuple(np.array([np.interp(t, ref_t, r[:, i]) for i in range(6)]) for r in (ref_s, ref_v, ref_a))

    def palm_target(s):   # the palm's grasp point where the reference puts it
        R = RotationMatrix(H[:3, :3]) @ RotationMatrix.MakeZRotation(s[3]) @ RotationMatrix.MakeYRotation(s[4]) \
            @ RotationMatrix.MakeXRotation(s[5])
        return s[:3] + g * R.matrix()[:, 2]

    t_end, n_f = close_after + duration, len(joints)
    times, gaps, speeds, shift = [], [], [], 0.0
    c_close = float(np.clip(closure(close_after), 0.0, 1.0))
    theta_close = angle(c_close)
    t = 0.0
    while t < t_end - 1e-12:
        if t <= close_after:
            theta = angle(float(np.clip(closure(t), 0.0, 1.0)))
        else:   # closing on at max_rate, from the tips a(c) apart to the fingers meeting on the axis at c = 1
            c = min(c_close + hand.max_rate * (t - close_after), 1.0)
            theta = theta_close + (closed - theta_close) * (c - c_close) / max(1.0 - c_close, 1e-9)
        s_ref, v_ref, a_ref = reference(t + dt)
        q_d, v_d = np.full(n_f, theta), np.zeros(n_f)
        if arm is not None:
            q_d, v_d = np.concatenate([q_d, s_ref]), np.concatenate([v_d, v_ref])
            actuation.FixValue(pctx, np.concatenate([np.zeros(n_f), feedforward * a_ref]))
        desired.FixValue(pctx, np.concatenate([q_d, v_d]))
        t = min(t + dt, t_end)
        sim.AdvanceTo(t)
        X_WB, X_WP = plant.EvalBodyPoseInWorld(pctx, body), plant.EvalBodyPoseInWorld(pctx, palm)
        palm_point = X_WP.multiply(np.array([0.0, 0.0, g]))
        p_obj = X_WB.inverse().multiply(palm_point.reshape(3, 1)).reshape(1, 3)
        V_palm = plant.EvalBodySpatialVelocityInWorld(pctx, palm).Shift(X_WB.translation() - X_WP.translation())
        v_rel = plant.EvalBodySpatialVelocityInWorld(pctx, body).translational() - V_palm.translational()
        times.append(t)
        gaps.append(float(_segment_distance(p_obj, s_lo, s_hi)[0]))
        speeds.append(float(np.linalg.norm(v_rel)))
        if arm is not None:
            shift = max(shift, float(np.linalg.norm(palm_point - palm_target(s_ref))))
    times, gaps, speeds = np.asarray(times), np.asarray(gaps), np.asarray(speeds)
    hold = times >= close_after - 1e-9
    held = bool(np.all(gaps[hold] <= hand.finger_length) and speeds[-1] < 0.1)
    return HoldResult(held, times, gaps, speeds, float(depth), shift, approach)


def palm_box(obj: str, hand: Hand, grasp_distance: float) -> tuple:
    """The palm of the contact check: a box in the hand frame, its face 3 mm behind the object's
    surface at the grasp distance (the object's axis ``grasp_distance`` along the hand's z).

    Returns
    -------
    ((float, float, float), float)
        The box's sizes along the hand's x, y, z and its centre's z [m].
    """
    if obj not in OBJECT_WIDTH:
        raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
    if not isinstance(hand, Hand) or hand.name not in HOLD_FINGERS:
        raise TypeError(f"hand must be a robots.hand.Hand of {sorted(HOLD_FINGERS)}, got {hand!r}")
    lay = HOLD_FINGERS[hand.name]
    z_face = check_positive(grasp_distance, "grasp_distance") - 0.5 * OBJECT_WIDTH[obj] - 0.003
    return (lay.palm_length, hand.aperture_open + 2.0 * lay.radius, 0.02), z_face - 0.01


def grasp_geometry(obj: str, n: int = 400) -> tuple:
    """The palm's grasp distance and the grasp segment of an object, read off its simulated grasp
    demonstrations (:func:`robots.workspace.grasp_demonstrations`, a fixed sample): the median
    distance of the hand to the object's axis and the range of the hand positions along it.

    Returns
    -------
    (float, (float, float))
        [m]
    """
    from robots.workspace import grasp_demonstrations

    p = grasp_demonstrations(obj, n, random_state=0)[:, :3, 3]
    return float(np.median(np.linalg.norm(p[:, :2], axis=1))), (float(p[:, 2].min()), float(p[:, 2].max()))


def catch_holds(system, outcome, lead: float = 0.05, duration: float = 0.5) -> HoldResult | None:
    """The contact check of one successful catch of a :class:`robots.catching.CatchingSystem`.

    The object is released at the tracker's estimate of the last sensor frame at least ``lead``
    before the closing step (``outcome.tracked_t``, ``outcome.tracked``); the hand follows its
    logged poses from then on (``outcome.t``, ``outcome.X``) on the arm's impedance at the
    posture of the closing step (:meth:`ArmImpedance.of_robot` with the loop's ``kp``, along the
    tracked object's velocity relative to the hand at the release); the fingers follow the loop's
    closure from the release.

    Parameters
    ----------
    system : robots.catching.CatchingSystem
    outcome : robots.catch_settings.CatchOutcome
        Of ``system.run``; a success.
    lead, duration : float
        [s]

    Returns
    -------
    HoldResult, or None when the outcome is no success or no estimate precedes the closing step.
    """
    from robots.catch_settings import CatchOutcome

    if not isinstance(outcome, CatchOutcome):
        raise TypeError(f"outcome must be a robots.catch_settings.CatchOutcome, got {type(outcome).__name__}")
    lead = check_float(lead, "lead", minimum=0.0)
    duration = check_positive(duration, "duration")
    if not outcome.success or not np.isfinite(outcome.close_time) or outcome.tracked is None:
        return None
    t_c = float(outcome.close_time)
    before = np.flatnonzero(np.asarray(outcome.tracked_t) <= t_c - lead + 1e-9)
    if before.size == 0:
        return None
    j = int(before[-1])
    t_r = float(outcome.tracked_t[j])
    t_log, c_log, X_log = np.asarray(outcome.t), np.asarray(outcome.closure), np.asarray(outcome.X)
    k_r = int(np.argmin(np.abs(t_log - t_r)))
    k_c = int(np.argmin(np.abs(t_log - t_c)))
    x_r = np.asarray(outcome.tracked[j], float)
    v_hand = (X_log[min(k_r + 1, len(t_log) - 1), :3, 3] - X_log[max(k_r - 1, 0), :3, 3]) / \
        max(t_log[min(k_r + 1, len(t_log) - 1)] - t_log[max(k_r - 1, 0)], 1e-9)
    arm = ArmImpedance.of_robot(system.robot, outcome.q[k_c], system.settings.kp, direction=x_r[7:10] - v_hand)
    dist, segment = grasp_geometry(system.obj)
    return grasp_holds(system.obj, system.hand, X_log[k_r], x_r,
                       lambda t: float(np.interp(t_r + t, t_log, c_log)), dist, segment, duration=duration,
                       close_after=t_c - t_r, hand_motion=(t_log[k_r:] - t_log[k_r], X_log[k_r:]), arm=arm)
