"""The iCub humanoid from ``icub-models`` (default ``iCubGazeboV2_5``), prepared for Drake.

Drake cannot load the iCub's STL meshes together with a SceneGraph, so :func:`icub_urdf`
rewrites the URDF before Drake parses it:

* every ``<visual>`` and ``<collision>`` with a mesh is dropped and replaced by primitive
  cylinders along the segments between consecutive joint origins (radii: estimates);
* the legs are removed (with the root welded to the world they cannot move the upper body;
  ``keep_legs=True`` keeps them as fixed joints), as are the massless leaf frames of the skin
  patches, IMUs and F/T sensors (≈150 bodies that only slow Drake down); the remaining joints
  other than torso, head and both arms are fixed (exposed: 3 + 3 + 7 + 7 = 20);
* the root link is welded to the world (world frame = iCub root frame: x backwards, y to the
  robot's right... precisely iCub's ``root_link`` frame, z up);
* every exposed joint gets an actuator (the URDF has no ``<transmission>`` elements) with an
  estimated 50 N·m effort limit (the Gazebo model's 50 kN·m limits are placeholders); for the
  same reason :class:`robots.plant.Robot` replaces its 50000 rad/s velocity limits by an
  estimated 5 rad/s.

Collision filters: Drake already filters bodies joined by a joint or welded together; the
plant builder in :mod:`robots.plant` additionally excludes every pair of bodies at most three
movable joints apart (:func:`adjacent_pairs`; three, because the iCub's shoulder
puts three joints within a few centimetres).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET

import numpy as np

__all__ = ["ICUB_MODEL", "ICUB_JOINTS", "icub_urdf", "adjacent_pairs"]

ICUB_MODEL = "iCubGazeboV2_5"

ICUB_JOINTS = (
    "torso_pitch", "torso_roll", "torso_yaw",
    "neck_pitch", "neck_roll", "neck_yaw",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
    "r_wrist_prosup", "r_wrist_pitch", "r_wrist_yaw",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow",
    "l_wrist_prosup", "l_wrist_pitch", "l_wrist_yaw",
)

_SEGMENT_RADIUS = {"torso": 0.06, "chest": 0.07, "neck": 0.03, "head": 0.06, "shoulder": 0.035,
                   "upper_arm": 0.03, "elbow": 0.03, "forearm": 0.027, "wrist": 0.022, "hand": 0.022}


def _radius(link: str) -> float:
    for key, r in _SEGMENT_RADIUS.items():
        if key in link:
            return r
    return 0.02


def _model_file(model: str) -> str:
    try:
        import icub_models
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the iCub needs icub-models: pip install 'probmp[robots]'") from exc
    if not isinstance(model, str):
        raise TypeError(f"model must be an icub-models model name (str), got {type(model).__name__}")
    try:
        path = icub_models.get_model_file(model)
    except FileNotFoundError as exc:
        raise ValueError(f"model must be an icub-models model name, got {model!r} ({exc})") from exc
    if path is None:
        raise ValueError(f"model must be an icub-models model name, got {model!r}")
    return str(path)


_LEG_JOINTS = ("r_hip_pitch", "l_hip_pitch")
_SENSOR_KEYS = ("skin", "gyro", "imu", "_ft", "contact")


def _subtree_links(root, start: str) -> set:
    children: dict[str, list[str]] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j.find("child").get("link"))
    out, stack = set(), [start]
    while stack:
        link = stack.pop()
        out.add(link)
        stack.extend(children.get(link, []))
    return out


def _remove_links(root, names: set) -> None:
    for el in list(root.findall("link")):
        if el.get("name") in names:
            root.remove(el)
    for j in list(root.findall("joint")):
        if j.find("child").get("link") in names or j.find("parent").get("link") in names:
            root.remove(j)


def _drop_legs(root) -> None:
    """Remove both legs: with the root welded they cannot move the upper body."""
    drop = set()
    for j in root.findall("joint"):
        if j.get("name") in _LEG_JOINTS:
            drop |= _subtree_links(root, j.find("child").get("link"))
    _remove_links(root, drop)


def _drop_sensor_frames(root) -> None:
    """Remove massless leaf links of skin patches, IMUs and F/T sensors (pure frames)."""
    while True:
        parents = {j.find("parent").get("link") for j in root.findall("joint")}
        drop = {el.get("name") for el in root.findall("link")
                if el.find("inertial") is None and el.get("name") not in parents
                and any(k in el.get("name") for k in _SENSOR_KEYS)}
        if not drop:
            return
        _remove_links(root, drop)


@functools.lru_cache(maxsize=8)
def icub_urdf(model: str = ICUB_MODEL, keep_legs: bool = False) -> str:
    """Return the iCub URDF text prepared for Drake (see the module docstring).

    Parameters
    ----------
    model : str
        An ``icub_models`` model name.
    keep_legs : bool
        Keep the legs (as fixed joints) instead of removing them.

    Returns
    -------
    str
        URDF text.
    """
    from robots.models.generate import segment_origin  # lazy: keep import of robots cheap

    root = ET.parse(_model_file(model)).getroot()
    # drop gazebo extensions and all mesh geometry
    for tag in ("gazebo",):
        for el in root.findall(tag):
            root.remove(el)
    if not keep_legs:
        _drop_legs(root)
    _drop_sensor_frames(root)
    links = {el.get("name"): el for el in root.findall("link")}
    for link in links.values():
        for kind in ("visual", "collision"):
            for el in link.findall(kind):
                if el.find("geometry/mesh") is not None:
                    link.remove(el)
    keep = set(ICUB_JOINTS)
    joints = root.findall("joint")
    for j in joints:
        if j.get("type") in ("revolute", "continuous", "prismatic") and j.get("name") not in keep:
            j.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "safety_controller"):
                for el in j.findall(tag):
                    j.remove(el)
    # primitive geometry: a cylinder from each link origin to each child joint origin
    seen = set()
    upper = ("torso", "chest", "neck", "head", "shoulder", "arm", "elbow", "forearm", "wrist", "hand")
    for j in joints:
        parent = j.find("parent").get("link")
        if not any(k in parent for k in upper) or "skin" in parent or "_ft" in parent:
            continue
        origin = j.find("origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) if origin is not None else np.zeros(3)
        key = (parent, tuple(np.round(xyz, 4)))
        if np.linalg.norm(xyz) < 0.02 or key in seen:
            continue
        seen.add(key)
        c, rpy, length = segment_origin(np.zeros(3), xyz)
        r = _radius(parent)
        for kind in ("visual", "collision"):
            el = ET.SubElement(links[parent], kind, {"name": f"{parent}_to_{j.get('name')}_{kind}"})
            ET.SubElement(el, "origin", {"xyz": " ".join(f"{v:.9g}" for v in c),
                                        "rpy": " ".join(f"{v:.9g}" for v in rpy)})
            geo = ET.SubElement(el, "geometry")
            ET.SubElement(geo, "cylinder", {"radius": f"{r:.4g}", "length": f"{max(length - r, 0.005):.9g}"})
    # weld the root link to the world
    weld = ET.SubElement(root, "joint", {"name": "world_weld", "type": "fixed"})
    ET.SubElement(weld, "parent", {"link": "world"})
    ET.SubElement(weld, "child", {"link": "root_link"})
    ET.SubElement(weld, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    return ET.tostring(root, encoding="unicode")


def adjacent_pairs(plant, model_instance, max_joints: int = 2) -> list[tuple]:
    """Pairs of bodies of ``model_instance`` at most ``max_joints`` movable joints apart.

    Parameters
    ----------
    plant : pydrake MultibodyPlant (finalized or not)
    model_instance : ModelInstanceIndex
    max_joints : int

    Returns
    -------
    list of (Body, Body)
    """
    if not callable(getattr(plant, "GetJointIndices", None)):
        raise TypeError(f"plant must be a pydrake MultibodyPlant, got {type(plant).__name__}")
    if isinstance(max_joints, bool) or not isinstance(max_joints, (int, np.integer)) or max_joints < 0:
        raise ValueError(f"max_joints must be an int >= 0, got {max_joints!r}")
    graph: dict[int, list[tuple[int, int]]] = {}
    for ji in plant.GetJointIndices(model_instance):
        joint = plant.get_joint(ji)
        a, b = int(joint.parent_body().index()), int(joint.child_body().index())
        w = 0 if joint.num_positions() == 0 else 1
        graph.setdefault(a, []).append((b, w))
        graph.setdefault(b, []).append((a, w))
    pairs = []
    for start in graph:
        # Dijkstra on 0/1 weights
        dist = {start: 0}
        frontier = [start]
        while frontier:
            nxt = []
            for u in frontier:
                for v, w in graph[u]:
                    d = dist[u] + w
                    if d <= max_joints and d < dist.get(v, 10**9):
                        dist[v] = d
                        nxt.append(v)
            frontier = nxt
        for v in dist:
            if v > start:
                pairs.append((start, v))
    from pydrake.multibody.tree import BodyIndex

    return [(plant.get_body(BodyIndex(a)), plant.get_body(BodyIndex(b))) for a, b in pairs]
