"""Bi-manual skills with a stick on the iCub (issue 20): detection, generalisation, sequencing.

Protocol (:mod:`robots.bimanual_experiment`): the tutor teaches ``lift`` (discrete, right hand
guides), ``stir`` (periodic, left hand) and ``lift_and_place`` (two discrete motions, right
hand), 4 demonstrations each; the learning phase sees the joint recordings only.

* **Detection**: guiding hand, periodic/discrete and the number of discrete motions on the 12
  taught demonstrations and on 20 further demonstrations of skills drawn with other parameters
  (:func:`robots.bimanual_tutor.random_skill`); ``detection_accuracy`` is the fraction with all
  three right.
* **Generalisation**: 20 new placements (shift 1–2.5 cm, rotation ±2–6° about the vertical, scale
  0.8–0.9 or 1.1–1.2) with speeds 0.5×–2×, cycling through the three skills, kept when the
  commanded hand poses are reachable (the IK oracle of the protocol; refused draws are counted).
  Per placement: the median over the executed motion of the tool-constraint error | ‖p_r − p_l‖ −
  L | [mm] and relative-orientation error [deg], and of the guiding hand's distance to the
  modulated skill [mm]; the JSON's ``tool_error_mm_median`` / ``guide_error_mm_median`` are the
  medians over the placements. Architectures: ``separated`` (expansion + learned redundancy
  resolution closed by 30 DLS steps), ``open_loop`` (the same learned maps without the DLS
  steps) and ``holistic`` (one ELM g → (q_r, q_l)). ``joint_limit_violations``: joint values of
  the architecture's command outside the limits, summed over the placements (the holistic
  command is its ELM output; the separated one comes from the limit-clipped DLS).
  The demonstrated placement (no modulation) is reported too.
* **Sequences**: ``lift_and_place`` (two primitives) with a new placement signalled at t = 1 s,
  executed by the sequencer and tracked on the Drake iCub (1 kHz, inverse dynamics); the largest
  joint-velocity change per 20 ms step against the bound 0.5 rad/s, with and without the
  modulation filter; the tool-constraint error of the plant's motion. Then two different skills,
  ``stir`` → ``lift`` (lift placed 8 mm lower), switching when the stir's cycles are done.

Measured (full settings, one BLAS thread): detection 12/12 taught and 20/20 further
demonstrations (autocorrelation peak ≥ 0.90 for every periodic one, ≤ 0.0 for every other one,
threshold 0.7); over 20 new placements (6 draws refused by the oracle; in 1 placement the
separated architecture's own reach check flagged a few samples) the median tool-constraint
error is 0.06 mm separated (max over placements 1.0 mm; angle 0.04°), 6.4 mm for its learned
maps without the DLS steps, 29.9 mm holistic (max 116 mm; angle 24°) — 460×; the guide's error
0.02 mm against 7.7 mm; joint-limit violations 0 against 16240 joint values of the holistic
command; at the demonstrated placement the holistic map is close (0.7 mm). The lift_and_place
sequence: largest joint-velocity change 0.13 rad/s per step with the filtered new placement
(3.9 rad/s unfiltered), in the plant 0.14 rad/s, tool error 0.06 mm median (1.1 mm max),
tracking error 0.009 rad. stir → lift: 0.32 rad/s, tool error 0.06 mm median, 2.1 mm max
(plant 0.11 mm, 0.29 rad/s).

Usage: ``python benchmarks/bimanual.py [--json PATH]`` (``PROBMP_QUICK=1``: 3 demonstrations per
skill, no SEDS refinement, 6 placements, 6 further demonstrations).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from probmp import quick_mode
from robots.bimanual import Modulation
from robots.bimanual_execution import evaluate_execution, simulate_in_plant
from robots.bimanual_experiment import detection_study, placement_study, teach_and_learn

JUMP_BOUND = 0.5
ARCHS = ("separated", "open_loop", "holistic")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--placements", type=int, default=None)
    args = ap.parse_args(argv)
    quick = quick_mode()
    n_demos, n_random = (3, 6) if quick else (4, 20)
    n_place = args.placements or (6 if quick else 20)
    t0 = time.time()
    setup = teach_and_learn(n_demos=n_demos, random_state=0, refine=not quick)
    t_learn = time.time() - t0
    taught = [d for ds_ in setup["demos"].values() for d in ds_]
    det = detection_study(setup["tutor"], n_random, taught, random_state=1)
    n_ok_taught = sum(r["correct"] for r in det["taught"])
    n_ok_random = sum(r["correct"] for r in det["random"])
    print(f"teaching + learning: {t_learn:.1f} s; detection: taught {n_ok_taught}/{len(det['taught'])}, "
          f"further {n_ok_random}/{len(det['random'])} (accuracy {det['accuracy']:.3f})")
    for r in det["taught"] + det["random"]:
        if not r["correct"]:
            print("  wrong:", r)
    periodic_r = [r["r_peak"] for r in det["taught"] + det["random"] if r["kind"] == "periodic"]
    other_r = [r["r_peak"] for r in det["taught"] + det["random"] if r["kind"] != "periodic"]
    print(f"  autocorrelation peak: periodic min {min(periodic_r):.3f}, discrete/sequence max {max(other_r):.3f}")

    # the demonstrated placement
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    demonstrated = {}
    for key in ARCHS:
        tool, guide = [], []
        for name in setup["skills"]:
            ev = evaluate_execution(seq.run([name], setup[key], check_reach=False), arms, stick)
            tool.append(np.median(ev["tool_error_mm"]))
            guide.append(np.median(ev["guide_error_mm"]))
        demonstrated[key] = {"tool_error_mm_median": float(np.median(tool)), "guide_error_mm_median": float(np.median(guide))}
        print(f"demonstrated placement, {key:9s}: tool {demonstrated[key]['tool_error_mm_median']:.2f} mm, "
              f"guide {demonstrated[key]['guide_error_mm_median']:.2f} mm")

    t0 = time.time()
    study = placement_study(setup, n_place, random_state=2)
    rows = study["placements"]
    print(f"{n_place} new placements ({study['refused']} draws refused by the reach oracle, "
          f"{study['reach_failures']} separated reach-check failures) in {time.time() - t0:.1f} s")
    print(" skill           speed  shift[mm]  angle  scale | tool mm (sep/open/hol)   guide mm (sep/open/hol)")
    for r in rows:
        print(f" {r['skill']:15s} {r['speed']:5.2f} {np.linalg.norm(r['shift']) * 1e3:7.1f} {r['angle_deg']:7.1f} "
              f"{r['scale']:6.2f} | " + " / ".join(f"{r[k]['tool_error_mm']:6.2f}" for k in ARCHS) + "   "
              + " / ".join(f"{r[k]['guide_error_mm']:6.2f}" for k in ARCHS))
    out = {"settings": {"quick": quick, "n_demos": n_demos, "n_placements": n_place, "n_random_demos": n_random,
                        "jump_bound_rad_s": JUMP_BOUND},
           "refused_placements": study["refused"], "separated_reach_failures": study["reach_failures"],
           "demonstrated": demonstrated, "placements": rows}
    for key in ARCHS:
        tool = [r[key]["tool_error_mm"] for r in rows]
        out[key] = {"tool_error_mm_median": float(np.median(tool)), "tool_error_mm_max": float(np.max(tool)),
                    "tool_angle_deg_median": float(np.median([r[key]["tool_angle_deg"] for r in rows])),
                    "guide_error_mm_median": float(np.median([r[key]["guide_error_mm"] for r in rows])),
                    "detection_accuracy": det["accuracy"],
                    "joint_limit_violations": int(sum(r[key]["joint_limit_violations"] for r in rows)),
                    "learned_map_violations": int(sum(r[key]["learned_map_violations"] for r in rows))}
        print(f"{key:9s}: tool {out[key]['tool_error_mm_median']:.2f} mm (max {out[key]['tool_error_mm_max']:.2f}), "
              f"angle {out[key]['tool_angle_deg_median']:.2f} deg, guide {out[key]['guide_error_mm_median']:.2f} mm, "
              f"joint-limit violations {out[key]['joint_limit_violations']} "
              f"(learned map's output: {out[key]['learned_map_violations']})")
    ratio = out["holistic"]["tool_error_mm_median"] / max(out["separated"]["tool_error_mm_median"], 1e-12)
    out["holistic_over_separated_tool_error"] = ratio

    # the two-primitive sequence with a mid-skill placement change, in the plant
    new = Modulation(shift=(0.008, -0.008, -0.005))
    signal = lambda t, k: new if t >= 1.0 else None          # noqa: E731
    ex = seq.run(["lift_and_place"], setup["separated"], signal=signal)
    ev = evaluate_execution(ex, arms, stick)
    ev_raw = evaluate_execution(seq.run(["lift_and_place"], setup["separated"], signal=signal,
                                        filter_modulation=False), arms, stick)
    t0 = time.time()
    sim = simulate_in_plant(ex, arms)
    ev_sim = evaluate_execution(sim, arms, stick)
    track = max(float(np.abs(sim.Q[a] - ex.Q[a]).max()) for a in ("right", "left"))
    out["sequence"] = {"switches_s": ex.switches, "max_velocity_jump": ev["max_velocity_jump"],
                       "max_velocity_jump_unfiltered": ev_raw["max_velocity_jump"],
                       "plant_max_velocity_jump": ev_sim["max_velocity_jump"],
                       "tool_error_mm_median": float(np.median(ev["tool_error_mm"])),
                       "plant_tool_error_mm_median": float(np.median(ev_sim["tool_error_mm"])),
                       "plant_tool_error_mm_max": float(np.max(ev_sim["tool_error_mm"])),
                       "plant_tracking_error_rad_max": track, "smooth": bool(ev["max_velocity_jump"] < JUMP_BOUND)}
    s = out["sequence"]
    print(f"sequence lift_and_place (switch at {ex.switches[1]:.2f} s, new placement at 1.0 s): largest joint-velocity "
          f"change per step {s['max_velocity_jump']:.3f} rad/s (bound {JUMP_BOUND}; unfiltered "
          f"{s['max_velocity_jump_unfiltered']:.3f}); plant ({time.time() - t0:.1f} s): tool "
          f"{s['plant_tool_error_mm_median']:.2f} mm median, {s['plant_tool_error_mm_max']:.2f} max, tracking "
          f"{track:.4f} rad, velocity change {s['plant_max_velocity_jump']:.3f} rad/s")
    # two different skills: stir (periodic, left hand guides) then lift (discrete, right hand), the
    # lift placed 8 mm lower (the lift from the stir's end reaches the edge of the arms' reach)
    two = [("stir", Modulation()), ("lift", Modulation(shift=(0.0, 0.0, -0.008)))]
    try:
        ex2 = seq.run(two, setup["separated"])
        reach_ok = True
    except ValueError:
        ex2, reach_ok = seq.run(two, setup["separated"], check_reach=False), False
    ev2 = evaluate_execution(ex2, arms, stick)
    ev2s = evaluate_execution(simulate_in_plant(ex2, arms), arms, stick)
    out["sequence_stir_lift"] = {"switches_s": ex2.switches, "reach_ok": reach_ok,
                                 "max_velocity_jump": ev2["max_velocity_jump"],
                                 "tool_error_mm_median": float(np.median(ev2["tool_error_mm"])),
                                 "tool_error_mm_max": float(np.max(ev2["tool_error_mm"])),
                                 "plant_tool_error_mm_median": float(np.median(ev2s["tool_error_mm"])),
                                 "plant_max_velocity_jump": ev2s["max_velocity_jump"]}
    s2 = out["sequence_stir_lift"]
    print(f"sequence stir -> lift (switch at {ex2.switches[1]:.2f} s, reach check {'passed' if reach_ok else 'FAILED'}): "
          f"velocity change {s2['max_velocity_jump']:.3f} rad/s, tool {s2['tool_error_mm_median']:.2f} mm median, "
          f"{s2['tool_error_mm_max']:.2f} max; plant tool {s2['plant_tool_error_mm_median']:.2f} mm, velocity change "
          f"{s2['plant_max_velocity_jump']:.3f} rad/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    print(f"bimanual: detection {det['accuracy']:.3f}; tool error separated {out['separated']['tool_error_mm_median']:.2f} mm "
          f"vs holistic {out['holistic']['tool_error_mm_median']:.2f} mm ({ratio:.1f}x); guide "
          f"{out['separated']['guide_error_mm_median']:.2f} vs {out['holistic']['guide_error_mm_median']:.2f} mm; "
          f"violations {out['separated']['joint_limit_violations']} vs {out['holistic']['joint_limit_violations']}")
    return out


if __name__ == "__main__":
    main()
