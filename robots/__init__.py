"""Drake plant models of the KUKA LWR 4+, Barrett WAM and iCub, and the robot applications.

``robots.load(name)`` returns a :class:`robots.plant.Robot` (``"kuka_lwr4"``, ``"barrett_wam"``,
``"icub"``). Submodules: :mod:`robots.dh` (DH tables and DH kinematics), :mod:`robots.plant`
(the Robot wrapper), :mod:`robots.chain` (batched numpy kinematics of serial chains),
:mod:`robots.ik` (damped-least-squares IK), :mod:`robots.sim` (closed-loop simulation on Drake's
Simulator), :mod:`robots.teaching` (simulated kinesthetic teaching and motor babbling),
:mod:`robots.throws` (thrown objects and the motion-capture sensor, numpy only),
:mod:`robots.placing` and :mod:`robots.placing_scene` (the WAM plate-then-bucket experiment and
its world), :mod:`robots.icub` (iCub model preparation), :mod:`robots.render` (matplotlib
drawings). Drake is imported lazily, only when a robot is loaded.
"""

from robots.plant import ROBOT_NAMES, Robot, load

__all__ = ["load", "Robot", "ROBOT_NAMES"]
