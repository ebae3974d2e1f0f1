"""Matplotlib 3-D drawings of a robot from its model's primitive geometry.

:func:`draw` draws every ``<cylinder>`` of the robot's URDF (the visual geometry of the generated
arms, and the primitive cylinders that replace the iCub's meshes) as a thick line segment placed
by the forward kinematics, plus coordinate triads of chosen frames. matplotlib is imported
lazily.
"""

from __future__ import annotations

import weakref
import xml.etree.ElementTree as ET

import numpy as np

__all__ = ["draw", "cylinders"]

_CYLINDERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # robot -> its cylinders


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF roll-pitch-yaw angles [rad] -> rotation matrix (3, 3), R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def cylinders(robot) -> list[tuple]:
    """The visual cylinders of the robot's URDF, in their links' frames (computed once per robot).

    Parameters
    ----------
    robot : robots.plant.Robot

    Returns
    -------
    list of tuple
        ``(link, p0, p1, radius, rgba)``: the link's name, the end points p0, p1 (3,) of the
        cylinder's axis in the link frame, its radius [m], and its colour (4-tuple) or None.
    """
    if not isinstance(getattr(robot, "urdf", None), str) or not hasattr(robot, "frames"):
        raise TypeError(f"robot must be a robots.plant.Robot, got {type(robot).__name__}")
    cached = _CYLINDERS.get(robot)
    if cached is not None:
        return cached
    root = ET.fromstring(robot.urdf)
    out = []
    for link in root.findall("link"):
        name = link.get("name")
        if name not in robot.frames:
            continue
        for vis in link.findall("visual"):
            cyl = vis.find("geometry/cylinder")
            if cyl is None:
                continue
            org = vis.find("origin")
            xyz = np.zeros(3) if org is None else np.array([float(v) for v in org.get("xyz", "0 0 0").split()])
            rpy = np.zeros(3) if org is None else np.array([float(v) for v in org.get("rpy", "0 0 0").split()])
            R = _rpy_matrix(*rpy)
            half = 0.5 * float(cyl.get("length")) * R[:, 2]
            color = vis.find("material/color")
            rgba = None if color is None else tuple(float(v) for v in color.get("rgba").split())
            out.append((name, xyz - half, xyz + half, float(cyl.get("radius")), rgba))
    _CYLINDERS[robot] = out
    return out


def draw(robot, q, ax=None, color=None, alpha: float = 1.0, frames=None, triad_length: float = 0.08,
         width_scale: float = 120.0):
    """Draw ``robot`` at configuration ``q`` on a 3-D axis.

    Parameters
    ----------
    robot : robots.plant.Robot
    q : array_like (n_q,)
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Created (in a new figure) if None.
    color : color, optional
        One colour for every link (default: the model's colours, grey otherwise).
    alpha : float
    frames : list of str, optional
        Frames drawn as RGB triads (default: the default frame).
    triad_length : float
        [m]
    width_scale : float
        Line width in points per metre of cylinder radius.

    Returns
    -------
    list of matplotlib artists
    """
    import matplotlib.pyplot as plt

    q = robot.check_q(q, single=True)
    if ax is None:
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
    artists = []
    poses = {}
    for link, p0, p1, radius, rgba in cylinders(robot):
        if link not in poses:
            poses[link] = robot.fk(q, link)
        X = poses[link]
        a = X[:3, :3] @ p0 + X[:3, 3]
        b = X[:3, :3] @ p1 + X[:3, 3]
        c = color if color is not None else (rgba[:3] if rgba is not None else (0.6, 0.6, 0.65))
        (line,) = ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color=c, alpha=alpha,
                          lw=max(0.8, radius * width_scale), solid_capstyle="round")
        artists.append(line)
    for f in ([robot.default_frame] if frames is None else frames):
        X = robot.fk(q, f)
        for k, c in enumerate(("r", "g", "b")):
            e = X[:3, 3] + triad_length * X[:3, k]
            (line,) = ax.plot([X[0, 3], e[0]], [X[1, 3], e[1]], [X[2, 3], e[2]], color=c, lw=1.2, alpha=alpha)
            artists.append(line)
    return artists
