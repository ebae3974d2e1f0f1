"""Denavit–Hartenberg tables of the KUKA LWR 4+, the Barrett WAM and the iCub arm, and batched DH kinematics.

Convention: **standard (distal) DH**, as in Spong/Siciliano and in Barrett's and iKin's tables.
The transform from frame i−1 to frame i is

    T_i(θ_i) = Rz(θ_i + offset_i) · Tz(d_i) · Tx(a_i) · Rx(α_i),

joint i rotates about z_{i−1}, and the end-effector (flange) frame is frame n. The URDFs of
``robots/models`` are generated from these tables (``robots/models/generate.py``) and the tests
check Drake's forward kinematics of those URDFs against :func:`dh_fk` to 1e-9 m.

Sources
-------
KUKA LWR 4+ : standard DH as used in De Luca's robotics course ("DH frames of the KUKA LWR4",
    Sapienza), in C. Gaz, F. Flacco, A. De Luca, "Identifying the dynamic model used by the
    KUKA LWR: a reverse engineering approach", ICRA 2014, and in DQ Robotics' ``DQ_KUKA``
    model: d = [0.31, 0, 0.4, 0, 0.39, 0, 0.078] m (d1 is 0.3105 in some sources; the 0.078 m
    flange offset is the LWR 4+ media flange), a = 0, α = [π/2, −π/2, −π/2, π/2, π/2, −π/2, 0].
Barrett WAM (7 DOF) : Barrett Technology, "WAM Arm Inertial Specifications" (standard DH):
    a = [0, 0, 0.045, −0.045, 0, 0, 0] m, α = [−π/2, π/2, −π/2, π/2, −π/2, π/2, 0],
    d = [0, 0, 0.55, 0, 0.3, 0, 0.06] m.
iCub arm (v2, with torso) : robotology/icub-main, ``src/libraries/iKin/src/iKinFwd.cpp``,
    ``iCubArm::allocate`` (versions 2.x; see also the iCub wiki page "ICubForwardKinematics").
    Base transform H0 maps iKin's chain to the iCub root frame; the joint order is
    torso pitch, roll, yaw, then the 7 arm joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_float

__all__ = ["DHTable", "DH_TABLES", "ICUB_ARM_DH", "ICUB_ARM_DH_URDF", "dh_fk", "dh_link_transform"]

_PI2 = np.pi / 2.0
_DEG = np.pi / 180.0


@dataclass(frozen=True)
class DHTable:
    """A standard-DH table of a serial chain of revolute joints.

    Attributes
    ----------
    a, d, alpha, offset : tuple of float, each (n,)
        Link length a_i [m], link offset d_i [m], twist α_i [rad], joint-angle offset [rad].
    base : tuple (4, 4) or None
        Transform from the reference frame to DH frame 0 (identity if None).
    tool : tuple (4, 4) or None
        Transform from DH frame n to the tool frame (identity if None).
    """

    a: tuple
    d: tuple
    alpha: tuple
    offset: tuple
    base: tuple | None = None
    tool: tuple | None = None

    def __post_init__(self):
        n = len(check_array(self.a, "a", ndim=1))
        for name in ("d", "alpha", "offset"):
            check_array(getattr(self, name), name, shape=(n,))
        for name in ("base", "tool"):
            if getattr(self, name) is not None:
                check_array(getattr(self, name), name, shape=(4, 4))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.a)

    def base_matrix(self) -> np.ndarray:
        """The base transform as an array (4, 4)."""
        return np.eye(4) if self.base is None else np.array(self.base, dtype=float)

    def tool_matrix(self) -> np.ndarray:
        """The tool transform as an array (4, 4)."""
        return np.eye(4) if self.tool is None else np.array(self.tool, dtype=float)


DH_TABLES = {
    # KUKA LWR 4+ (see module docstring for sources)
    "kuka_lwr4": DHTable(
        a=(0.0,) * 7,
        d=(0.31, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078),
        alpha=(_PI2, -_PI2, -_PI2, _PI2, _PI2, -_PI2, 0.0),
        offset=(0.0,) * 7,
    ),
    # Barrett WAM 7-DOF, Barrett "WAM Arm Inertial Specifications"
    "barrett_wam": DHTable(
        a=(0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0),
        d=(0.0, 0.0, 0.55, 0.0, 0.3, 0.0, 0.06),
        alpha=(-_PI2, _PI2, -_PI2, _PI2, -_PI2, _PI2, 0.0),
        offset=(0.0,) * 7,
    ),
}

# iKin iCubArm v2.x (iKinFwd.cpp, iCubArm::allocate, version >= 2.0): (a, d, alpha, offset)
_ICUB_H0 = ((0.0, -1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
ICUB_ARM_DH = {
    "right": DHTable(
        a=(0.032, 0.0, -0.0233647, 0.0, 0.0, -0.015, 0.015, 0.0, 0.0, 0.0625),
        d=(0.0, -0.0055, -0.1433, -0.10774, 0.0, -0.15228, 0.0, -0.1413, 0.0, 0.02598),
        alpha=(_PI2, _PI2, _PI2, _PI2, -_PI2, -_PI2, _PI2, _PI2, _PI2, 0.0),
        offset=(0.0, -_PI2, -105.0 * _DEG, -_PI2, -_PI2, -105.0 * _DEG, 0.0, -_PI2, _PI2, np.pi),
        base=_ICUB_H0,
    ),
    "left": DHTable(
        a=(0.032, 0.0, 0.0233647, 0.0, 0.0, 0.015, -0.015, 0.0, 0.0, 0.0625),
        d=(0.0, -0.0055, -0.1433, 0.10774, 0.0, 0.15228, 0.0, 0.1413, 0.0, -0.02598),
        alpha=(_PI2, _PI2, -_PI2, -_PI2, _PI2, -_PI2, _PI2, _PI2, _PI2, 0.0),
        offset=(0.0, -_PI2, 105.0 * _DEG, _PI2, -_PI2, 75.0 * _DEG, 0.0, -_PI2, _PI2, 0.0),
        base=_ICUB_H0,
    ),
}


def _ini_table(rows, h0, hn) -> DHTable:
    rows = np.asarray(rows, dtype=float)
    return DHTable(a=tuple(rows[:, 0]), d=tuple(rows[:, 1]), alpha=tuple(rows[:, 2] * _DEG),
                   offset=tuple(rows[:, 3] * _DEG),
                   base=tuple(map(tuple, np.asarray(h0, float).reshape(4, 4))),
                   tool=tuple(map(tuple, np.asarray(hn, float).reshape(4, 4))))


# DH tables of the iCub 2.5 arm re-derived from its URDF by IIT (icub-tech-iit,
# "icub-forward-kinematics-inspection", model/dhParams_v2.5_{right,left}_hand.ini): (A, D, alpha°,
# offset°), H0 and HN. They differ from iKin's tables above by up to ~7 mm in individual
# lengths (e.g. D6 = -0.15906 vs -0.15228 m), which is why that study exists.
_IIT_H0 = (1, 0, 0, 0, 0, 0, -1, 0.0269348, 0, 1, 0, 0, 0, 0, 0, 1)
ICUB_ARM_DH_URDF = {
    "right": _ini_table(
        [[0.032, 0.0269347998092650, 90.0, 90.0],
         [0.0, -0.0054975, -90.0, 90.0],
         [0.0233646633351783, -0.1428, -90.0, -104.99999492786972],
         [0.0, -0.106989110133286, 90.0, 90.0],
         [-2.32609163678972e-07, 3.94469938130596e-08, 90.0, 90.0],
         [0.015, -0.15906, 90.0, -104.99999492786972],
         [0.015, 0.0, 90.0, -180.0],
         [7.00000000000700e-06, -0.1423, -90.0, 89.99999999999478],
         [0.0, 0.0, -90.0, -90.0],
         [0.0592582408027778, -0.0250567, -180.0, 178.361103386002]],
        _IIT_H0,
        (0.999590929422652, 0.0286002415367102, 0, 0, -0.0286002415367102, 0.999590929422652, 0, 0,
         0, 0, 1, 0, 0, 0, 0, 1)),
    "left": _ini_table(
        [[0.032, 0.0269347998092650, 90.0, 90.0],
         [0.0, -0.0054975, -90.0, 90.0],
         [0.0233646634339099, -0.1428, -90.0, -75.00000507213026],
         [0.0, 0.106989231615539, -90.0, 90.0],
         [-1.11495382602822e-07, -3.94469938334076e-08, -90.0, 90.0],
         [0.015, 0.15906, -90.0, -104.99999492786978],
         [0.015, 0.0, -90.0, -180.0],
         [6.99999999999312e-06, 0.1423, 90.0, 89.99999999999635],
         [0.0, -0.0003, -90.0, -90.0],
         [0.0592582408027778, -0.0250567, 0.0, -178.361103386002]],
        _IIT_H0,
        (0.999590929422652, 0.0286002415367100, 0, 0, -0.0286002415367102, 0.999590929422652, 0, 0,
         0, 0, 1, 0, 0, 0, 0, 1)),
}


def dh_link_transform(theta, a: float, d: float, alpha: float) -> np.ndarray:
    """Standard-DH transform Rz(θ)·Tz(d)·Tx(a)·Rx(α), batched over θ.

    Parameters
    ----------
    theta : ndarray (m,)

    Returns
    -------
    ndarray (m, 4, 4)
    """
    theta = check_array(theta, "theta", ndim=1, min_rows=0)
    for v, name in ((a, "a"), (d, "d"), (alpha, "alpha")):
        check_float(v, name)
    m = theta.shape[0]
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros((m, 4, 4))
    T[:, 0, 0] = ct
    T[:, 0, 1] = -st * ca
    T[:, 0, 2] = st * sa
    T[:, 0, 3] = a * ct
    T[:, 1, 0] = st
    T[:, 1, 1] = ct * ca
    T[:, 1, 2] = -ct * sa
    T[:, 1, 3] = a * st
    T[:, 2, 1] = sa
    T[:, 2, 2] = ca
    T[:, 2, 3] = d
    T[:, 3, 3] = 1.0
    return T


def dh_fk(table: DHTable | str, q, all_frames: bool = False) -> np.ndarray:
    """Forward kinematics from a standard-DH table.

    Parameters
    ----------
    table : DHTable or str
        A table or a key of :data:`DH_TABLES`.
    q : array_like (n,) or (m, n)
        Joint angles [rad].
    all_frames : bool
        Return every DH frame 0..n instead of only frame n.

    Returns
    -------
    ndarray (4, 4) or (m, 4, 4); with ``all_frames`` (n+1, 4, 4) or (m, n+1, 4, 4)
        Pose of the last DH frame (or of all frames) in the reference frame.
    """
    if isinstance(table, str):
        if table not in DH_TABLES:
            raise ValueError(f"table must be one of {sorted(DH_TABLES)}, got {table!r}")
        table = DH_TABLES[table]
    if not isinstance(table, DHTable):
        raise TypeError(f"table must be a DHTable or a name of {sorted(DH_TABLES)}, got {type(table).__name__}")
    q = check_array(q, "q")
    single = q.ndim == 1
    Q = np.atleast_2d(q)
    if Q.ndim != 2 or Q.shape[1] != table.n:
        raise ValueError(f"q must have {table.n} joint values per configuration, got shape {q.shape}")
    m = Q.shape[0]
    T = np.broadcast_to(table.base_matrix(), (m, 4, 4)).copy()
    frames = [T]
    for i in range(table.n):
        T = T @ dh_link_transform(Q[:, i] + table.offset[i], table.a[i], table.d[i], table.alpha[i])
        frames.append(T)
    if table.tool is not None:
        T = T @ table.tool_matrix()
        frames[-1] = T
    out = np.stack(frames, axis=1) if all_frames else T
    return out[0] if single else out
