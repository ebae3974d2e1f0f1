"""Finger models of the catching hands: a closure variable, its actuator and its finger joints.

Neither the iCub model of icub-models nor our LWR 4+ has finger joints, so the catching loop
(:mod:`robots.catching`) simulates the fingers here, beside the Drake arm, as a **reduced
closure model**: one closure variable c ∈ [0, 1] (0 open, 1 closed), driven by the finger
DS of :class:`ds.cds.CoupledDS` through a first-order actuator with a speed limit
(``max_rate``, closure per second), integrated at the control rate; a fixed synergy maps c to
the finger joints (``joint_angles``) and to the **aperture** between the thumb and the
fingers, a(c) = ``aperture_open`` (1 − c). The fingers are not bodies of the Drake plant in
the closed loop (their mass is small beside the arm's); their contact is judged geometrically
(an object wider than the aperture is blocked by the fingers, :mod:`robots.catching`).

Hands (dimensions **estimated**, not measured):

* ``"icub"``: modelled on the iCub hand (Schmitz et al., 2010) — thumb (opposition held), index
  and middle fingers, ring + little coupled; 4 closure joints driven by one synergy; the
  palm's grasp point 3.5 cm in front of the hand frame along its approach axis z; aperture
  open 10 cm; full closure in 0.2 s (the real hand's tendons are slower; a simulated
  hand, as in the report's iCub simulation);
* ``"kuka_lwr4"``: a three-finger hand of the Barrett BH8-series layout on the flange (two
  spreading fingers and a fixed thumb, one flexion joint each, spread held at 0), aperture
  open 14 cm, full closure in 0.2 s (faster than the BH8's ~1 s specification: a
  catching hand needs it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_positive

__all__ = ["Hand", "HANDS", "OBJECT_WIDTH", "hand_for"]

#: Width of each thrown object where it is grasped [m] (estimated; :mod:`robots.throws`):
#: the handles of the hammer and the racket, the bottles' body, the ball's diameter.
OBJECT_WIDTH = {"hammer": 0.03, "racket": 0.03, "bottle_half": 0.065, "bottle_empty": 0.065, "ball": 0.066}


@dataclass(frozen=True)
class Hand:
    """A reduced closure model of a robot hand (module docstring).

    Parameters
    ----------
    name : str
    imitates : str
        The real hand the model follows.
    finger_joints : tuple of str
    closed_angles : tuple of float
        Finger joint angles at c = 1 [rad] (0 at c = 0).
    aperture_open : float
        Thumb–finger distance of the open hand [m].
    max_rate : float
        Closure speed limit [1/s].
    finger_length : float
        Reach of the fingers from the palm's grasp point [m].
    """

    name: str
    imitates: str
    finger_joints: tuple
    closed_angles: tuple
    aperture_open: float
    max_rate: float
    finger_length: float

    def __post_init__(self):
        for name in ("aperture_open", "max_rate", "finger_length"):
            check_positive(getattr(self, name), name)
        angles = check_array(self.closed_angles, "closed_angles", ndim=1)
        if len(angles) != len(self.finger_joints):
            raise ValueError(f"closed_angles must have one angle per finger joint ({len(self.finger_joints)}), got {len(angles)}")

    def step(self, c: float, rate: float, dt: float) -> float:
        """c ← clip(c + dt · clip(rate, ±max_rate), 0, 1): one actuator step of the closure."""
        r = min(max(float(rate), -self.max_rate), self.max_rate)
        return min(max(float(c) + dt * r, 0.0), 1.0)

    def aperture(self, c) -> np.ndarray:
        """Thumb–finger distance a(c) = aperture_open (1 − c) [m]."""
        return self.aperture_open * (1.0 - np.clip(np.asarray(c, float), 0.0, 1.0))

    def blocking_closure(self, width: float) -> float:
        """The closure at which the aperture equals ``width``: beyond it an object of that width
        can no longer enter the hand (the fingers have closed on it, or hit it)."""
        width = check_positive(width, "width")
        return float(np.clip(1.0 - width / self.aperture_open, 0.0, 1.0))

    def joint_angles(self, c) -> np.ndarray:
        """Finger joint angles (n, n_fingers) of closures c (n,) by the synergy."""
        c = np.clip(check_array(c, "c").reshape(-1), 0.0, 1.0)
        return c[:, None] * np.asarray(self.closed_angles)[None]


HANDS = {
    "icub": Hand("icub_hand", "iCub hand (reduced: thumb, index, middle, ring+little on one synergy)",
                 ("r_thumb_distal", "r_index_distal", "r_middle_distal", "r_pinky"), (1.2, 1.5, 1.5, 1.6),
                 0.10, 5.0, 0.07),
    "kuka_lwr4": Hand("bh_three_finger", "Barrett BH8-series three-finger hand (flexion only, spread fixed)",
                      ("finger_1", "finger_2", "thumb"), (2.2, 2.2, 2.2), 0.14, 5.0, 0.10),
}


def hand_for(robot: str) -> Hand:
    """The hand model of a robot name (``"icub"`` or ``"kuka_lwr4"``)."""
    if robot not in HANDS:
        raise ValueError(f"robot must be one of {sorted(HANDS)}, got {robot!r}")
    return HANDS[robot]
