"""The bi-manual experiment's protocol (issue 20): taught skills, the new placements, the studies.

Imported by ``benchmarks/bimanual.py``, the figures ``fig12_bimanual.py`` and
``fig13_architecture.py``, the notebook ``08_bimanual.ipynb`` and the tests, so that they all run
the same settings.

* **Taught skills** (:data:`TAUGHT`): ``"lift"`` (discrete, guided by the right hand), ``"stir"``
  (periodic, left hand), ``"lift_and_place"`` (a sequence of two discrete motions, right hand);
  ``n_demos`` demonstrations each (4 by default) from :class:`robots.bimanual_tutor.Tutor`.
* **Learning** (:func:`teach_and_learn`): :func:`robots.bimanual.learn_skill` per skill, one
  redundancy resolution per arm from all demonstrations, the holistic maps per skill.
* **New placements** (:func:`draw_placement`), outside the demonstrated ones (whose start points
  vary by 4 mm and which are not rotated or scaled): a shift of 1–2.5 cm in a uniformly drawn
  direction, a rotation about the vertical of ±(2–6)°, a scale in [0.8, 0.9] ∪ [1.1, 1.2], a
  speed log-uniform in [0.5, 2]. The iCub's reach with a stick held in both hands is small (the
  wrists' ranges are ±20–25°), so a drawn placement is kept only when the commanded hand poses
  are reachable — an oracle independent of the learned redundancy resolution: damped
  least squares from the grasp posture (80 iterations) reaches every commanded pose within
  1 mm and 0.01 rad. Refused draws are counted and reported.
"""

from __future__ import annotations

import numpy as np

from probmp.validation import check_int, check_random_state
from robots.bimanual import Modulation, analyse, learn_redundancy, learn_skill
from robots.bimanual_execution import HolisticArchitecture, SeparatedArchitecture, Sequencer, evaluate_execution
from robots.bimanual_tutor import GRASP_POSTURE, Tutor, default_skill, random_skill
from robots.dual_arm import ARMS, DualArm

__all__ = ["TAUGHT", "FIGURE_PLACEMENTS", "teach_and_learn", "figure_setup", "draw_placement", "reachable", "detection_study", "placement_study"]

#: name -> (kind, guiding hand)
TAUGHT = {"lift": ("discrete", "right"), "stir": ("periodic", "left"), "lift_and_place": ("sequence", "right")}

#: One reachable new placement per skill (checked by the reach oracle in the benchmark's ranges),
#: shown by Figs. 12 and 13.
FIGURE_PLACEMENTS = {
    "lift": Modulation(speed=1.5, shift=(0.006, -0.011, -0.006), angle=np.radians(4.0), scale=1.15),
    "stir": Modulation(speed=0.7, shift=(0.004, 0.010, 0.008), angle=np.radians(-3.5), scale=0.85),
    "lift_and_place": Modulation(speed=1.3, shift=(-0.008, -0.006, -0.007), angle=np.radians(3.0), scale=0.88)}


def teach_and_learn(n_demos: int = 4, random_state=0, refine: bool = True, tutor=None) -> dict:
    """Teach the three skills and run the learning phase.

    Returns
    -------
    dict with ``tutor``, ``arms``, ``demos`` (name -> list), ``skills`` (name -> Skill),
    ``redundancy``, ``separated``, ``open_loop`` (the separated architecture without the DLS
    steps), ``holistic``, ``sequencer``
    """
    n_demos = check_int(n_demos, "n_demos", minimum=1, maximum=100)
    rng = check_random_state(random_state)
    if tutor is not None and not isinstance(tutor, Tutor):
        raise TypeError(f"tutor must be a robots.bimanual_tutor.Tutor, got {type(tutor).__name__}")
    tutor = Tutor() if tutor is None else tutor
    arms = tutor.arms
    demos = {name: tutor.teach(dict(default_skill(kind, guide), name=name), n_demos, rng)
             for name, (kind, guide) in TAUGHT.items()}
    skills = {name: learn_skill(d, arms, name=name, refine=refine) for name, d in demos.items()}
    redundancy = learn_redundancy([x for d in demos.values() for x in d], arms)
    return {"tutor": tutor, "arms": arms, "demos": demos, "skills": skills, "redundancy": redundancy,
            "separated": SeparatedArchitecture(arms, redundancy),
            "open_loop": SeparatedArchitecture(arms, redundancy, refine_iter=0),
            "holistic": HolisticArchitecture.learn(demos, arms), "sequencer": Sequencer(skills)}


def figure_setup(quick: bool) -> dict:
    """The skills of Figs. 12 and 13: :func:`teach_and_learn` with 4 demonstrations and SEDS
    refinement, or in quick mode 3 demonstrations without refinement (``random_state`` 0)."""
    if not isinstance(quick, (bool, np.bool_)):
        raise TypeError(f"quick must be a bool, got {type(quick).__name__}")
    return teach_and_learn(n_demos=3 if quick else 4, random_state=0, refine=not quick)


def draw_placement(rng) -> Modulation:
    """One new placement and speed from the ranges of the module docstring (rng: a Generator)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    direction = rng.standard_normal(3)
    shift = direction / np.linalg.norm(direction) * rng.uniform(0.01, 0.025)
    angle = np.radians(rng.uniform(2.0, 6.0)) * rng.choice([-1.0, 1.0])
    scale = rng.choice([rng.uniform(0.8, 0.9), rng.uniform(1.1, 1.2)])
    speed = float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))
    return Modulation(speed=speed, shift=tuple(shift), angle=float(angle), scale=float(scale))


def reachable(arms, T_cmd: dict, tol=(1e-3, 1e-2)) -> bool:
    """Whether DLS from the grasp posture reaches every commanded hand pose (the oracle)."""
    if not isinstance(arms, DualArm):
        raise TypeError(f"arms must be a robots.dual_arm.DualArm, got {type(arms).__name__}")
    if not isinstance(T_cmd, dict) or set(T_cmd) != set(ARMS):
        raise ValueError("T_cmd must be a dict arm -> (n, 4, 4) hand poses for both arms")
    for arm in ARMS:
        _, pe, re = arms.ik(arm, T_cmd[arm], GRASP_POSTURE, n_iter=80)
        if np.max(pe) > tol[0] or np.max(re) > tol[1]:
            return False
    return True


def detection_study(tutor, n_random: int = 20, taught=None, random_state=1) -> dict:
    """Guiding-hand and periodic/discrete (and segment count) detection on taught and new demos.

    Returns
    -------
    dict with ``taught`` and ``random`` lists of per-demonstration rows and ``accuracy`` (the
    fraction of all demonstrations with guide, periodicity and segment count all correct)
    """
    if not isinstance(tutor, Tutor):
        raise TypeError(f"tutor must be a robots.bimanual_tutor.Tutor, got {type(tutor).__name__}")
    n_random = check_int(n_random, "n_random", minimum=0, maximum=10_000)
    rng = check_random_state(random_state)
    rows = {"taught": [], "random": []}

    def row(d):
        a = analyse(d, tutor.arms)
        truth = d.truth
        ok_g = a.guide == truth["guide"]
        ok_k = a.periodic == (truth["kind"] == "periodic") and (a.periodic or len(a.segments) == truth["n_segments"])
        return {"kind": truth["kind"], "guide": truth["guide"], "detected_guide": a.guide,
                "detected_periodic": a.periodic, "segments": len(a.segments), "r_peak": a.r_peak,
                "return_ratio": a.return_ratio, "correct": bool(ok_g and ok_k)}

    for d in taught or []:
        rows["taught"].append(row(d))
    for _ in range(n_random):
        rows["random"].append(row(tutor.demonstrate(random_skill(rng), rng)))
    allrows = rows["taught"] + rows["random"]
    rows["accuracy"] = float(np.mean([r["correct"] for r in allrows])) if allrows else float("nan")
    return rows


def placement_study(setup: dict, n_placements: int = 20, random_state=2, max_draws: int = 400) -> dict:
    """Execute the skills at new placements and speeds under every architecture.

    The placements cycle through the taught skills. Per placement and architecture: the medians
    over the executed motion of the tool-constraint distance error [mm] and angle [deg] and of
    the guide's error [mm], and the raw output's joint-limit violations.

    Returns
    -------
    dict with ``placements`` (rows), ``refused`` (draws the oracle found unreachable),
    ``reach_failures`` (placements where the separated architecture's own reach check failed;
    their numbers are still recorded, without the check)
    """
    if not isinstance(setup, dict) or not {"sequencer", "arms", "tutor", "skills"} <= set(setup):
        raise ValueError("setup must be the dict of teach_and_learn")
    n_placements = check_int(n_placements, "n_placements", minimum=1, maximum=10_000)
    rng = check_random_state(random_state)
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    names = list(setup["skills"])
    rows, refused, failures, draws = [], 0, 0, 0
    while len(rows) < n_placements:
        draws += 1
        if draws > max_draws:
            raise RuntimeError(f"only {len(rows)} reachable placements in {max_draws} draws")
        name = names[len(rows) % len(names)]
        mod = draw_placement(rng)
        probe = seq.run([(name, mod)], setup["open_loop"], check_reach=False)
        if not reachable(arms, probe.T_cmd):
            refused += 1
            continue
        row = {"skill": name, "speed": mod.speed, "shift": list(mod.shift), "angle_deg": float(np.degrees(mod.angle)),
               "scale": mod.scale}
        for key in ("separated", "open_loop", "holistic"):
            try:
                ex = seq.run([(name, mod)], setup[key])
                row["separated_reach_ok"] = row.get("separated_reach_ok", True)
            except ValueError:
                failures += key == "separated"
                row["separated_reach_ok"] = False
                ex = seq.run([(name, mod)], setup[key], check_reach=False)
            ev = evaluate_execution(ex, arms, stick)
            row[key] = {"tool_error_mm": float(np.median(ev["tool_error_mm"])),
                        "tool_angle_deg": float(np.median(ev["tool_angle_deg"])),
                        "guide_error_mm": float(np.median(ev["guide_error_mm"])),
                        "tool_error_mm_max": float(np.max(ev["tool_error_mm"])),
                        "joint_limit_violations": ev["joint_limit_violations"],
                        "learned_map_violations": ev["learned_map_violations"],
                        "max_joint_velocity": ev["max_joint_velocity"]}
        rows.append(row)
    return {"placements": rows, "refused": refused, "reach_failures": failures}
