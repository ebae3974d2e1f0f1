"""Simulated throws of rigid objects and a motion-capture-like sensor.

The simulator integrates the free flight of a rigid body (Newton for the centre of
mass, Euler's equations for the rotation) with a fixed-step fourth-order
Runge-Kutta scheme that is vectorised over throws (numpy only: no Drake, so this
module imports without it). Each object has

* a mass and a principal inertia rotated by a fixed rotation, so that its inertia
  tensor is **not diagonal** in the object's frame;
* a point of interest (the grasp point) offset from the centre of mass;
* quadratic aerodynamic drag that depends on the orientation of the object
  relative to the air flow (one drag area per body axis), and a quadratic drag
  torque;
* for the half-full bottle, sloshing is approximated by an extra **linear**
  damping torque on the angular velocity (the liquid drags the rotation and
  dissipates energy) — a modelling choice, not a fluid simulation.

Masses, dimensions and drag coefficients are plausible values for a tennis ball,
a 0.5 l PET bottle, a claw hammer and a tennis racket; they are **not measured**.

Conventions: quaternions are unit ``(w, x, y, z)`` and map the object frame to the
world frame; the angular velocity ``omega`` is expressed in the object frame
(``q_dot = 1/2 q ⊗ (0, omega)``); gravity is ``(0, 0, -9.81)`` m/s² (``GRAVITY``, the
constant the flight models of :mod:`ds.flight` know). Quaternion helpers:
:mod:`probmp.rotations`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ds.flight.features import GRAVITY
from probmp.rotations import quat_exp, quat_multiply, quat_normalize, quat_to_matrix, rotate
from probmp.validation import check_array, check_int, check_positive, check_random_state

__all__ = ["GRAVITY", "AIR_DENSITY", "ObjectSpec", "OBJECTS", "Throw", "Measurements", "MocapSensor",
           "simulate_throws", "make_dataset", "throws_toward"]

AIR_DENSITY = 1.2  # kg / m^3
#: upper bound on frames x substeps x throws of one ``simulate_throws`` call (a sane size)
MAX_STEPS = 5e8


# --------------------------------------------------------------------- objects
@dataclass(frozen=True)
class ObjectSpec:
    """Physical parameters of a thrown rigid object (plausible, not measured).

    Parameters
    ----------
    name : str
    mass : float
        kg.
    principal_inertia : tuple of 3 floats
        Principal moments about the centre of mass, kg m².
    principal_rotation : tuple of 3 floats
        Rotation vector from the principal axes to the object frame; non-zero, so
        the inertia tensor in the object frame is not diagonal.
    grasp_offset : tuple of 3 floats
        Position of the point of interest relative to the centre of mass, in the
        object frame, m.
    drag_area : tuple of 3 floats
        Drag coefficient times reference area for flow along each object axis, m²;
        the drag force is ``-1/2 ρ |v| R diag(drag_area) Rᵀ v``.
    drag_torque : float
        Quadratic drag torque coefficient, ``τ = -drag_torque |ω| ω``, N m s².
    slosh_damping : float
        Linear damping torque ``τ = -slosh_damping ω`` (N m s) standing in for the
        sloshing liquid of a half-full bottle (0 for rigid objects).
    omega_range : tuple of 2 floats
        Range of the initial spin rate of simulated throws, rad/s.
    """

    name: str
    mass: float
    principal_inertia: tuple
    principal_rotation: tuple
    grasp_offset: tuple
    drag_area: tuple
    drag_torque: float = 0.0
    slosh_damping: float = 0.0
    omega_range: tuple = (0.0, 10.0)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name must be a non-empty str, got {self.name!r}")
        check_positive(self.mass, "mass")
        check_array(self.principal_inertia, "principal_inertia", shape=(3,), positive=True)
        for name in ("principal_rotation", "grasp_offset"):
            check_array(getattr(self, name), name, shape=(3,))
        area = check_array(self.drag_area, "drag_area", shape=(3,))
        if np.any(area < 0):
            raise ValueError(f"drag_area must be >= 0, got {self.drag_area!r}")
        check_positive(self.drag_torque, "drag_torque", strict=False)
        check_positive(self.slosh_damping, "slosh_damping", strict=False)
        spin = check_array(self.omega_range, "omega_range", shape=(2,))
        if spin[0] < 0 or spin[1] < spin[0]:
            raise ValueError(f"omega_range must be (low, high) with 0 <= low <= high, got {self.omega_range!r}")

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor (3, 3) about the centre of mass in the object frame."""
        R = quat_to_matrix(quat_exp(np.asarray(self.principal_rotation, dtype=float)))
        return R @ np.diag(self.principal_inertia) @ R.T


OBJECTS: dict[str, ObjectSpec] = {
    # tennis ball: hollow sphere r = 3.3 cm; point of interest = its centre
    "ball": ObjectSpec("ball", 0.057, (4.1e-5, 4.1e-5, 4.1e-5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                       (1.9e-3, 1.9e-3, 1.9e-3), 1e-8, 0.0, (0.0, 15.0)),
    # empty 0.5 l PET bottle with cap (axis = z), grasped at the neck
    "bottle_empty": ObjectSpec("bottle_empty", 0.035, (1.5e-4, 1.6e-4, 4.0e-5), (0.12, -0.08, 0.10),
                               (0.0, 0.0, 0.085), (1.3e-2, 1.3e-2, 3.0e-3), 2e-6, 0.0, (2.0, 12.0)),
    # half-full bottle: water in the lower half moves the centre of mass down;
    # sloshing approximated by a linear damping torque (time constant ~1 s)
    "bottle_half": ObjectSpec("bottle_half", 0.285, (1.3e-3, 1.35e-3, 1.5e-4), (0.10, 0.12, -0.06),
                              (0.0, 0.0, 0.12), (1.3e-2, 1.3e-2, 3.0e-3), 2e-6, 1.2e-3, (2.0, 10.0)),
    # claw hammer, 0.6 kg, handle along z; centre of mass near the head, grasped
    # on the handle 15 cm from it
    "hammer": ObjectSpec("hammer", 0.6, (6.0e-3, 6.4e-3, 4.0e-4), (0.15, -0.10, 0.20),
                         (0.0, 0.01, -0.15), (6.0e-3, 4.0e-3, 1.5e-3), 1e-5, 0.0, (6.0, 14.0)),
    # tennis racket, 0.3 kg, handle along z, face normal x; grasped on the handle
    # 20 cm below the centre of mass; strings are porous (drag area ~0.5 x head)
    "racket": ObjectSpec("racket", 0.30, (1.6e-2, 1.45e-2, 1.5e-3), (0.08, 0.12, -0.15),
                         (0.0, 0.0, -0.20), (3.0e-2, 4.0e-3, 2.0e-3), 2e-5, 0.0, (5.0, 12.0)),
}


def _object(obj) -> ObjectSpec:
    if isinstance(obj, ObjectSpec):
        return obj
    if isinstance(obj, str) and obj in OBJECTS:
        return OBJECTS[obj]
    raise ValueError(f"obj must be an ObjectSpec or one of {sorted(OBJECTS)}, got {obj!r}")


# ------------------------------------------------------------------- dynamics
def _rigid_body_derivative(state, spec: ObjectSpec, I, I_inv):
    """Time derivative of states (n, 13) = (com, com velocity, q, omega_body)."""
    v = state[:, 3:6]
    q = state[:, 6:10]
    w = state[:, 10:13]
    R = quat_to_matrix(q)
    v_body = np.einsum("nji,nj->ni", R, v)  # Rᵀ v
    speed = np.linalg.norm(v, axis=1, keepdims=True)
    f_body = -0.5 * AIR_DENSITY * speed * np.asarray(spec.drag_area) * v_body
    acc = GRAVITY + np.einsum("nij,nj->ni", R, f_body) / spec.mass
    spin = np.linalg.norm(w, axis=1, keepdims=True)
    torque = -spec.drag_torque * spin * w - spec.slosh_damping * w
    w_dot = (torque - np.cross(w, w @ I.T)) @ I_inv.T
    q_dot = 0.5 * quat_multiply(q, np.concatenate([np.zeros((len(w), 1)), w], axis=1))
    return np.concatenate([v, acc, q_dot, w_dot], axis=1)


@dataclass
class Throw:
    """Ground truth of one simulated throw, sampled at the sensor rate.

    Attributes
    ----------
    obj : str
    t : ndarray (T,)
        Time, s.
    position : ndarray (T, 3)
        Grasp-point position, m.
    quaternion : ndarray (T, 4)
        Object orientation (object -> world), continuous in sign.
    velocity : ndarray (T, 3)
        Grasp-point velocity, m/s.
    omega : ndarray (T, 3)
        Angular velocity in the object frame, rad/s.
    com : ndarray (T, 3)
        Centre-of-mass position, m.
    """

    obj: str
    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    com: np.ndarray

    def __post_init__(self):
        if not isinstance(self.obj, str):
            raise TypeError(f"obj must be a str, got {type(self.obj).__name__}")
        t = check_array(self.t, "t", ndim=1)
        for name, width in (("position", 3), ("quaternion", 4), ("velocity", 3), ("omega", 3), ("com", 3)):
            check_array(getattr(self, name), name, shape=(len(t), width))

    @property
    def state(self) -> np.ndarray:
        """Flight state (T, 13): grasp point, quaternion, grasp-point velocity, omega."""
        return np.concatenate([self.position, self.quaternion, self.velocity, self.omega], axis=1)


def simulate_throws(obj, n_throws: int = 1, duration: float = 1.1, rate: float = 120.0,
                    substeps: int = 8, initial_state=None, random_state=None) -> list[Throw]:
    """Simulate ``n_throws`` throws of one object (RK4, vectorised over throws).

    Parameters
    ----------
    obj : str or ObjectSpec
        One of ``OBJECTS`` ('ball', 'bottle_half', 'bottle_empty', 'hammer', 'racket').
    n_throws : int
    duration : float
        Flight time simulated, s.
    rate : float
        Output sampling rate, Hz.
    substeps : int
        RK4 steps per output sample.
    initial_state : array_like (n_throws, 13), optional
        Centre of mass (3), its velocity (3), quaternion (4), body angular velocity
        (3). By default drawn at random: released near (0, 0, 1.5) m towards +x at
        3-4.5 m/s with an upward 2-3.5 m/s, uniformly random orientation, spin axis
        uniform on the sphere and spin rate uniform in ``spec.omega_range``.
    random_state : None, int or Generator

    Returns
    -------
    list of Throw
    """
    spec = _object(obj)
    n_throws = check_int(n_throws, "n_throws", minimum=1)
    duration = check_positive(duration, "duration")
    rate = check_positive(rate, "rate")
    substeps = check_int(substeps, "substeps", minimum=1)
    n_frames = np.floor(duration * rate + 1e-9) + 1
    if n_frames * substeps * n_throws > MAX_STEPS:
        raise ValueError(f"duration * rate * substeps * n_throws must be <= {MAX_STEPS:.0e} integration steps, "
                         f"got duration={duration!r}, rate={rate!r}, substeps={substeps}, n_throws={n_throws}")
    rng = check_random_state(random_state)
    if initial_state is None:
        x0 = _random_initial_states(spec, n_throws, rng)
    else:
        x0 = check_array(initial_state, "initial_state", shape=(n_throws, 13)).copy()
        norms = np.linalg.norm(x0[:, 6:10], axis=1)
        if np.any(norms < 1e-9):
            bad = int(np.argmin(norms))
            raise ValueError(f"initial_state[:, 6:10] must be non-zero quaternions, got norm {norms[bad]:.3g} in row {bad}")
        x0[:, 6:10] = x0[:, 6:10] / norms[:, None]
    I = spec.inertia
    I_inv = np.linalg.inv(I)
    n_out = int(n_frames)
    h = 1.0 / (rate * substeps)
    out = np.empty((n_out, n_throws, 13))
    x = x0
    out[0] = x
    deriv = _rigid_body_derivative
    for i in range(1, n_out):
        for _ in range(substeps):
            k1 = deriv(x, spec, I, I_inv)
            k2 = deriv(x + 0.5 * h * k1, spec, I, I_inv)
            k3 = deriv(x + 0.5 * h * k2, spec, I, I_inv)
            k4 = deriv(x + h * k3, spec, I, I_inv)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            x[:, 6:10] = quat_normalize(x[:, 6:10])
        out[i] = x
    t = np.arange(n_out) / rate
    r = np.asarray(spec.grasp_offset, dtype=float)
    throws = []
    for j in range(n_throws):
        s = out[:, j]
        q = s[:, 6:10]
        w = s[:, 10:13]
        pos = s[:, 0:3] + rotate(q, np.broadcast_to(r, (n_out, 3)))
        vel = s[:, 3:6] + rotate(q, np.cross(w, r))
        throws.append(Throw(spec.name, t.copy(), pos, q.copy(), vel, w.copy(), s[:, 0:3].copy()))
    return throws


def _random_initial_states(spec: ObjectSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    com = np.array([0.0, 0.0, 1.5]) + rng.uniform(-0.1, 0.1, size=(n, 3))
    vel = np.column_stack([rng.uniform(3.0, 4.5, n), rng.uniform(-0.4, 0.4, n), rng.uniform(2.0, 3.5, n)])
    q = quat_normalize(rng.standard_normal((n, 4)))
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    w = axis * rng.uniform(*spec.omega_range, size=(n, 1))
    return np.concatenate([com, vel, q, w], axis=1)


# --------------------------------------------------------------------- sensor
@dataclass
class Measurements:
    """Motion-capture frames of one throw.

    Attributes
    ----------
    t : ndarray (T,)
    position : ndarray (T, 3)
        Measured grasp-point position; NaN on dropped frames.
    quaternion : ndarray (T, 4)
        Measured orientation (sign made continuous); NaN on dropped frames.
    valid : ndarray (T,) of bool
        False on dropped frames.
    outlier : ndarray (T,) of bool
        True on frames corrupted by a gross outlier (ground truth, for evaluation).
    """

    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    valid: np.ndarray
    outlier: np.ndarray

    def __post_init__(self):
        t = check_array(self.t, "t", ndim=1)
        # dropped frames are NaN: only the shapes and flags are checked
        check_array(self.position, "position", shape=(len(t), 3), finite=False)
        check_array(self.quaternion, "quaternion", shape=(len(t), 4), finite=False)
        for name in ("valid", "outlier"):
            flags = np.asarray(getattr(self, name))
            if flags.dtype != bool or flags.shape != (len(t),):
                raise ValueError(f"{name} must be a bool array of shape ({len(t)},), got {flags.dtype} {flags.shape}")

    @property
    def z(self) -> np.ndarray:
        """Measurement vectors (T, 7): position and quaternion."""
        return np.concatenate([self.position, self.quaternion], axis=1)


@dataclass
class MocapSensor:
    """A motion-capture-like sensor of the grasp point's position and orientation.

    Parameters
    ----------
    rate : float
        Frame rate, Hz (100-240 in practice). Must divide the throw's sampling rate.
    noise_position : float
        Standard deviation of the position noise, m.
    noise_rotation : float
        Standard deviation of the orientation noise (per axis of a small random
        rotation), rad.
    drop_rate : float
        Probability that a frame is dropped (NaN).
    outlier_rate : float
        Probability that a frame is a gross outlier (a marker swap or a reflection):
        its position jumps by ``outlier_scale`` in a random direction and its
        orientation is random.
    outlier_scale : float
        Size of a gross position outlier, m.
    random_state : None, int or Generator
    """

    rate: float = 120.0
    noise_position: float = 1e-3
    noise_rotation: float = np.deg2rad(0.5)
    drop_rate: float = 0.0
    outlier_rate: float = 0.0
    outlier_scale: float = 0.3
    random_state: object = None
    _rng: np.random.Generator = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        """Check the sensor's settings (raises ``ValueError``/``TypeError`` naming the field)."""
        check_positive(self.rate, "rate")
        check_positive(self.noise_position, "noise_position", strict=False)
        check_positive(self.noise_rotation, "noise_rotation", strict=False)
        check_positive(self.outlier_scale, "outlier_scale", strict=False)
        for name in ("drop_rate", "outlier_rate"):
            value = check_positive(getattr(self, name), name, strict=False)
            if not value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)!r}")
        if not (self.random_state is None or isinstance(self.random_state, (int, np.integer, np.random.Generator))) \
                or isinstance(self.random_state, (bool, np.bool_)):
            raise TypeError(f"random_state must be None, an int or a numpy Generator, got {type(self.random_state).__name__}")

    def _generator(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = check_random_state(self.random_state)
        return self._rng

    def measure(self, throw: Throw) -> Measurements:
        """Measure one throw (frames at ``rate``, subsampled from the throw's samples)."""
        if not isinstance(throw, Throw):
            raise TypeError(f"throw must be a Throw, got {type(throw).__name__}")
        self.check()  # fields may have been changed since construction
        rng = self._generator()
        if len(throw.t) < 2:
            raise ValueError("throw must have at least 2 samples")
        throw_rate = 1.0 / (throw.t[1] - throw.t[0])
        ratio = throw_rate / self.rate
        step = int(round(ratio))
        if step < 1 or abs(ratio - step) > 1e-6:
            raise ValueError(f"rate ({self.rate} Hz) must divide the throw's sampling rate ({throw_rate:.6g} Hz)")
        idx = np.arange(0, len(throw.t), step)
        T = len(idx)
        pos = throw.position[idx] + self.noise_position * rng.standard_normal((T, 3))
        noise_q = quat_exp(self.noise_rotation * rng.standard_normal((T, 3)))
        quat = quat_multiply(throw.quaternion[idx], noise_q)
        outlier = rng.random(T) < self.outlier_rate
        n_out = int(outlier.sum())
        if n_out:
            direction = rng.standard_normal((n_out, 3))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            pos[outlier] += self.outlier_scale * direction
            quat[outlier] = quat_normalize(rng.standard_normal((n_out, 4)))
        # continuous quaternion sign (relative to the previous frame)
        for i in range(1, T):
            if np.dot(quat[i], quat[i - 1]) < 0:
                quat[i] = -quat[i]
        valid = rng.random(T) >= self.drop_rate
        valid[0] = True  # the tracker needs a first frame
        pos[~valid] = np.nan
        quat[~valid] = np.nan
        return Measurements(throw.t[idx].copy(), pos, quat, valid, outlier & valid)


def make_dataset(obj, n_throws: int, duration: float = 1.1, sensor: MocapSensor | None = None,
                 sim_rate: float | None = None, random_state=None):
    """Reproducible dataset of ``n_throws`` throws of one object and their mocap frames.

    Parameters
    ----------
    obj : str or ObjectSpec
    n_throws : int
    duration : float
        s.
    sensor : MocapSensor, optional
        Default: 120 Hz, 1 mm / 0.5° noise, no drops, no outliers. Its own
        ``random_state`` is ignored: the dataset's ``random_state`` drives it.
    sim_rate : float, optional
        Sampling rate of the ground truth (default: the sensor rate).
    random_state : None, int or Generator

    Returns
    -------
    throws : list of Throw
    measurements : list of Measurements
    """
    rng = check_random_state(random_state)
    sensor = MocapSensor() if sensor is None else sensor
    if not isinstance(sensor, MocapSensor):
        raise TypeError(f"sensor must be a MocapSensor, got {type(sensor).__name__}")
    sim_rate = sensor.rate if sim_rate is None else check_positive(sim_rate, "sim_rate")
    throws = simulate_throws(obj, n_throws, duration=duration, rate=sim_rate, random_state=rng)
    own = MocapSensor(sensor.rate, sensor.noise_position, sensor.noise_rotation, sensor.drop_rate,
                      sensor.outlier_rate, sensor.outlier_scale, rng)
    return throws, [own.measure(th) for th in throws]


def throws_toward(obj: str, n: int, aim_low, aim_high, front, distance: float = 3.0,
                  flight_time=(0.7, 0.9), rate: float = 120.0, random_state=None):
    """Throws of :mod:`robots.throws` aimed at a box around a robot from ``distance`` in front of it.

    Each throw aims (ballistically, before drag) its centre of mass at a point uniform in the
    box [aim_low, aim_high], released ``distance`` metres away along ``front`` (horizontal)
    at the same height, with a flight time uniform in ``flight_time``, a uniformly random
    orientation and the object's spin range; it is simulated (drag, rotation) for the flight
    time plus 0.15 s.

    Parameters
    ----------
    obj : str
        An object of :data:`robots.throws.OBJECTS`.
    n : int
    aim_low, aim_high : array_like (3,)
    front : array_like (3,)
        Direction from the robot to the thrower.
    distance : float
        [m]
    flight_time : (float, float)
        [s]
    rate : float
        Samples per second [Hz].
    random_state : None, int or Generator

    Returns
    -------
    list of robots.throws.Throw
    """
    if obj not in OBJECTS:
        raise ValueError(f"obj must be one of {sorted(OBJECTS)}, got {obj!r}")
    n = check_int(n, "n", minimum=1, maximum=10**6)
    lo, hi = check_array(aim_low, "aim_low", shape=(3,)), check_array(aim_high, "aim_high", shape=(3,))
    d = check_array(front, "front", shape=(3,))
    d = d / np.linalg.norm(d)
    rng = check_random_state(random_state)
    aim = rng.uniform(lo, hi, (n, 3))
    T = rng.uniform(flight_time[0], flight_time[1], n)
    start = aim + float(distance) * d
    g = np.array([0.0, 0.0, -9.81])
    v = (aim - start - 0.5 * g * T[:, None] ** 2) / T[:, None]
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    w = axis * rng.uniform(*OBJECTS[obj].omega_range, (n, 1))
    x0 = np.concatenate([start, v, q, w], 1)
    duration = float(flight_time[1]) + 0.15
    return simulate_throws(obj, n, duration=duration, rate=rate, initial_state=x0, random_state=rng)
