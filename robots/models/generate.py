"""Generate the URDFs of the KUKA LWR 4+ and the Barrett WAM from their DH tables (one source of truth).

Run ``python -m robots.models.generate`` to rewrite ``kuka_lwr4.urdf`` and ``barrett_wam.urdf``
next to this file; the generated files are committed, and a test checks that they are up to date.

Frame convention (standard DH, see :mod:`robots.dh`): the URDF link ``link_i`` carries the frame
F_{i-1}·Rz(θ_i), i.e. DH frame i−1 rotated by joint i. Joint i+1 is then placed on ``link_i`` at
C_i = Tz(d_i)·Tx(a_i)·Rx(α_i) and rotates about its own z axis, so that the pose of ``link_i``
equals F_{i-1}(q)·Rz(q_i) and the fixed frame ``ee`` = ``link_7``·C_7 is exactly the DH flange
frame F_7. Inertial data given in DH frame i (Barrett's convention) are mapped into ``link_i``
through C_i. Collision and visual geometry are primitive cylinders and spheres along the DH
segments (radii: estimates from the robots' drawings).

Every parameter below names its source; ``# EST`` marks an estimate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robots.dh import DH_TABLES

_DEG = np.pi / 180.0

# --------------------------------------------------------------------------- parameters
ROBOTS = {
    "kuka_lwr4": {
        "dh": DH_TABLES["kuka_lwr4"],
        # KUKA LWR 4+ specification (KUKA Roboter, "LWR 4+" data sheet): ±170°, ±120°, ...
        "lower": [-170 * _DEG, -120 * _DEG, -170 * _DEG, -120 * _DEG, -170 * _DEG, -120 * _DEG, -170 * _DEG],
        "upper": [170 * _DEG, 120 * _DEG, 170 * _DEG, 120 * _DEG, 170 * _DEG, 120 * _DEG, 170 * _DEG],
        # KUKA LWR 4+ data sheet, max. joint speeds 110/110/128/128/204/184/184 °/s
        "velocity": [v * _DEG for v in (110, 110, 128, 128, 204, 184, 184)],
        # KUKA LWR 4+ data sheet, max. joint torques 176/176/100/100/100/38/38 Nm
        "effort": [176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0],
        # EST: link masses chosen to total ≈14.6 kg of moving links (the LWR 4+ weighs 16 kg with
        # its base); C. Gaz, F. Flacco, A. De Luca (ICRA 2014) and Jubien, Gautier & Janot (2014)
        # identify dynamic coefficients (grouped parameters), not these per-link values.
        "mass": [2.7, 2.7, 2.7, 2.7, 1.7, 1.6, 0.3],
        "com": None,  # EST: segment midpoints (computed below)
        "inertia": None,  # EST: solid cylinders of radius 0.06 m along the segments
        "damping": [0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.05],  # EST viscous friction [N m s/rad]
        # EST reflected rotor inertias (harmonic drives, ratio ≈ 160) [kg m²]
        "rotor_inertia": [0.30, 0.30, 0.20, 0.20, 0.10, 0.05, 0.05],
        "radius": [0.065, 0.065, 0.06, 0.06, 0.055, 0.05, 0.04],  # EST from drawings
        "base_radius": 0.08,
        "base_height": 0.11,  # EST: visual only; the base is welded to the world
    },
    "barrett_wam": {
        "dh": DH_TABLES["barrett_wam"],
        # Barrett WAM user manual, joint ranges [rad]
        "lower": [-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0],
        "upper": [2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0],
        # EST joint speed limits [rad/s] (WAM practice values; motor no-load speeds / gear ratio
        # are far higher)
        "velocity": [2.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0],
        # EST peak joint torques [N m] (motor peak torque × gear ratio, rounded down)
        "effort": [75.0, 75.0, 40.0, 40.0, 10.0, 10.0, 4.0],
        # Barrett "WAM Arm Inertial Specifications" (AC-02), 7-DOF without hand; mass [kg]
        "mass": [10.768, 3.8749, 1.8023, 2.4007, 0.12376, 0.41797, 0.068648],
        # same source: centre of mass in DH frame i [m]
        "com": [
            [-0.0044342, 0.12189, -0.00066489],
            [-0.0023698, 0.031056, 0.015421],
            [-0.038259, 0.20751, 0.00003309],
            [0.0049851, -0.00022942, 0.13272],
            [0.00008921, 0.0051122, 0.0043582],
            [0.00012262, -0.017032, 0.024683],
            [-0.00007974, 0.00016313, -0.0032355],
        ],
        # same source: inertia about the COM in DH frame i [kg m²]: xx, xy, xz, yy, yz, zz
        "inertia": [
            [0.29486, -0.0079502, -0.00009311, 0.11350, -0.00018711, 0.25065],
            [0.026068, -0.00001346, -0.00011701, 0.014722, 0.00003659, 0.019348],
            [0.13672, -0.016804, 0.00000510, 0.0058835, -0.00000530, 0.13951],
            [0.057193, 0.00001467, 0.00008193, 0.057165, -0.00009417, 0.0030044],
            [0.00005587, 0.00000026, 0.0, 0.00007817, -0.00000083, 0.00006594],
            [0.00093106, 0.00000148, -0.00000201, 0.00049833, -0.00022162, 0.00057483],
            [0.00003845, -0.00000019, 0.00000002, 0.00003878, -0.00000004, 0.00007408],
        ],
        "damping": [0.5, 0.5, 0.3, 0.3, 0.05, 0.05, 0.02],  # EST viscous friction [N m s/rad]
        # reflected rotor inertia ρ²·J_m: rotor inertias 9.293e-5 (J1–4), 1.472e-5 (J5–6),
        # 1.349e-6 (J7) kg m² from Barrett's motor data; EST gear ratios 42, 28.25, 28.25, 18,
        # 9.48, 9.48, 14.93
        "rotor_inertia": [42.0**2 * 9.293e-5, 28.25**2 * 9.293e-5, 28.25**2 * 9.293e-5,
                          18.0**2 * 9.293e-5, 9.48**2 * 1.472e-5, 9.48**2 * 1.472e-5,
                          14.93**2 * 1.349e-6],
        "radius": [0.08, 0.06, 0.045, 0.045, 0.04, 0.04, 0.035],  # EST from drawings
        "base_radius": 0.1,
        "base_height": 0.35,  # EST: visual only (the shoulder axes are 0.346 m above the mount)
    },
}

# simple two-finger hand frames on the flange (EST geometry, massless frames)
HAND = {"palm": (0.0, 0.0, 0.04), "finger_1_tip": (0.0, 0.035, 0.12), "finger_2_tip": (0.0, -0.035, 0.12)}


# --------------------------------------------------------------------------- helpers
def _fmt(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _rx(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw angles of a rotation matrix, R = Rz(y)·Ry(p)·Rx(r).

    Parameters
    ----------
    R : ndarray (3, 3)

    Returns
    -------
    ndarray (3,)
        (roll, pitch, yaw) [rad]; at gimbal lock roll = 0.
    """
    pitch = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-9:
        roll = np.arctan2(R[2, 1], R[2, 2])
        yaw = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = np.arctan2(-R[0, 1], R[1, 1])
    return np.array([roll, pitch, yaw])


def segment_origin(p0, p1):
    """Placement of a URDF cylinder whose axis runs from p0 to p1.

    Parameters
    ----------
    p0, p1 : array_like (3,)

    Returns
    -------
    xyz : ndarray (3,)
        Centre of the cylinder.
    rpy : ndarray (3,)
        Orientation taking the cylinder's z axis onto p1 − p0.
    length : float
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    v = p1 - p0
    length = float(np.linalg.norm(v))
    z = v / length
    # rotation taking e_z to z
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    return (p0 + p1) / 2.0, rpy_from_matrix(R), length


def _cylinder(name, xyz, rpy, radius, length, rgba, collision=True) -> str:
    geo = f'<geometry><cylinder radius="{radius:.6g}" length="{length:.12g}"/></geometry>'
    org = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
    out = f'    <visual name="{name}">{org}{geo}<material name="{name}_mat"><color rgba="{rgba}"/></material></visual>\n'
    if collision:
        out += f'    <collision name="{name}">{org}{geo}</collision>\n'
    return out


def _inertia_cylinder(mass, p1, radius):
    """EST: COM and inertia (about COM, link frame) of a solid cylinder from 0 to p1."""
    length = float(np.linalg.norm(p1))
    com = np.asarray(p1, float) / 2.0
    if length < 1e-9:
        I = np.eye(3) * 0.4 * mass * radius**2  # a sphere
        return com, I
    _, rpy, _ = segment_origin(np.zeros(3), p1)
    # inertia in the cylinder frame then rotate
    Ic = np.diag([mass * (3 * radius**2 + length**2) / 12.0] * 2 + [mass * radius**2 / 2.0])
    r, p, y = rpy
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    R = Rz @ Ry @ _rx(r)
    return com, R @ Ic @ R.T


# --------------------------------------------------------------------------- URDF writer
def make_urdf(name: str) -> str:
    """The URDF text of a robot generated from its DH table and inertial parameters.

    Parameters
    ----------
    name : str
        A key of :data:`ROBOTS` (``"kuka_lwr4"``, ``"barrett_wam"``).

    Returns
    -------
    str
    """
    P = ROBOTS[name]
    dh = P["dh"]
    n = dh.n
    grey, orange, dark = "0.75 0.75 0.78 1", "0.95 0.5 0.1 1", "0.25 0.25 0.28 1"
    out = [f'<?xml version="1.0"?>\n<!-- Generated by robots/models/generate.py from the DH table in robots/dh.py: do not edit. -->\n'
           f'<robot name="{name}" xmlns:drake="http://drake.mit.edu">\n']
    # base (welded to the world)
    bh = P["base_height"]
    out.append('  <link name="base">\n')
    out.append('    <inertial><origin xyz="0 0 0"/><mass value="5"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>\n')
    out.append(_cylinder("base_vis", (0, 0, -bh / 2 + 0.02), (0, 0, 0), P["base_radius"], bh, dark, collision=False))
    out.append('  </link>\n')
    out.append('  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>\n')
    parent = "base"
    C_prev_xyz, C_prev_rpy = np.zeros(3), np.zeros(3)
    for i in range(n):
        link = f"link_{i + 1}"
        a, d, alpha = dh.a[i], dh.d[i], dh.alpha[i]
        Rc = _rx(alpha)
        pc = np.array([a, 0.0, d])  # origin of DH frame i (= joint i+1) in link_i
        r = P["radius"][i]
        # inertial
        m = P["mass"][i]
        if P["com"] is None:
            com, I = _inertia_cylinder(m, pc if np.linalg.norm(pc) > 1e-9 else np.zeros(3), r)
        else:
            com = pc + Rc @ np.asarray(P["com"][i])
            xx, xy, xz, yy, yz, zz = P["inertia"][i]
            I_dh = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            I = Rc @ I_dh @ Rc.T
        out.append(f'  <link name="{link}">\n')
        out.append(f'    <inertial><origin xyz="{_fmt(com)}" rpy="0 0 0"/><mass value="{m:.12g}"/>'
                   f'<inertia ixx="{I[0, 0]:.12g}" ixy="{I[0, 1]:.12g}" ixz="{I[0, 2]:.12g}" '
                   f'iyy="{I[1, 1]:.12g}" iyz="{I[1, 2]:.12g}" izz="{I[2, 2]:.12g}"/></inertial>\n')
        # geometry: joint housing along z, then the d segment (along z) and the a segment (along x)
        out.append(_cylinder(f"{link}_joint", (0, 0, 0), (0, 0, 0), r, 2.2 * r, orange if i % 2 else grey))
        if abs(d) > 2.2 * r:
            xyz, rpy, L = segment_origin((0, 0, np.sign(d) * 1.1 * r), (0, 0, d - np.sign(d) * 1.1 * r))
            out.append(_cylinder(f"{link}_d", xyz, rpy, 0.85 * r, L, grey))
        if abs(a) > 1e-9:
            xyz, rpy, L = segment_origin((0, 0, d), (a, 0, d))
            out.append(_cylinder(f"{link}_a", xyz, rpy, 0.7 * r, L + 1e-3, grey, collision=False))
        out.append('  </link>\n')
        j = f"joint_{i + 1}"
        out.append(f'  <joint name="{j}" type="revolute"><parent link="{parent}"/><child link="{link}"/>'
                   f'<origin xyz="{_fmt(C_prev_xyz)}" rpy="{_fmt(C_prev_rpy)}"/><axis xyz="0 0 1"/>'
                   f'<limit lower="{P["lower"][i]:.12g}" upper="{P["upper"][i]:.12g}" '
                   f'velocity="{P["velocity"][i]:.12g}" effort="{P["effort"][i]:.12g}"/>'
                   f'<dynamics damping="{P["damping"][i]:.6g}"/></joint>\n')
        out.append(f'  <transmission name="{j}_trans"><type>transmission_interface/SimpleTransmission</type>'
                   f'<joint name="{j}"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>'
                   f'<actuator name="{j}_motor"><mechanicalReduction>1</mechanicalReduction>'
                   f'<drake:rotor_inertia value="{P["rotor_inertia"][i]:.9g}"/><drake:gear_ratio value="1"/></actuator>'
                   f'</transmission>\n')
        parent = link
        C_prev_xyz, C_prev_rpy = pc, np.array([alpha, 0.0, 0.0])
    # flange (DH frame n), palm and fingertips
    out.append('  <link name="ee"/>\n')
    out.append(f'  <joint name="ee_fixed" type="fixed"><parent link="{parent}"/><child link="ee"/>'
               f'<origin xyz="{_fmt(C_prev_xyz)}" rpy="{_fmt(C_prev_rpy)}"/></joint>\n')
    out.append('  <link name="hand">\n')
    out.append(_cylinder("hand_palm", (0, 0, 0.02), (0, 0, 0), 0.04, 0.04, dark, collision=False))
    for k, s in ((1, 1.0), (2, -1.0)):
        xyz, rpy, L = segment_origin((0, s * 0.035, 0.04), (0, s * 0.035, 0.12))
        out.append(_cylinder(f"hand_finger_{k}", xyz, rpy, 0.008, L, dark, collision=False))
    out.append('  </link>\n')
    out.append('  <joint name="hand_fixed" type="fixed"><parent link="ee"/><child link="hand"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>\n')
    for fname, xyz in HAND.items():
        out.append(f'  <link name="{fname}"/>\n')
        out.append(f'  <joint name="{fname}_fixed" type="fixed"><parent link="ee"/><child link="{fname}"/>'
                   f'<origin xyz="{_fmt(xyz)}" rpy="0 0 0"/></joint>\n')
    out.append('</robot>\n')
    return "".join(out)


def main() -> None:
    here = Path(__file__).resolve().parent
    for name in ROBOTS:
        (here / f"{name}.urdf").write_text(make_urdf(name))


if __name__ == "__main__":
    main()
