"""Figs. 4–5 as one diagram: the stages of the catching loop, as the code runs them, with measured rates.

The stages are those of :class:`robots.catching.CatchingSystem` (module docstring of
:mod:`robots.catching`); one throw of the hammer at the iCub is run to measure them, one BLAS
thread: the median time of a sensor frame (tracker + prediction + planner + the grasp choice of
:class:`robots.catch_choice.CatchChoice`) and of a control
step's DS and finger update, the damped-least-squares IK step (:func:`robots.ik.dls_velocity`),
and the real-time factor of the 1 kHz Drake simulation.

Usage: ``python figures/fig04_pipeline.py [--out DIR]`` (``PROBMP_QUICK=1``: smaller models).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from probmp import quick_mode  # noqa: E402
from robots.catch_setup import build_system, demo_throw  # noqa: E402


def _control_step_ms(system):
    spec = importlib.util.spec_from_file_location("bench_catching", Path(__file__).parents[1] / "benchmarks" / "catching.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.control_step_ms(system)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="probmp-figures")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    system, aim = build_system("icub", "hammer", quick=quick_mode())
    s = system.settings
    throw = demo_throw(system, aim, random_state=1)
    system.run(throw, random_state=0)   # compiles the kernels: the rates are those of the second, warm run
    out = system.run(throw, random_state=0)
    frame_ms = 1e3 * float(np.median(out.sensor_frame_s))
    ds_ms = 1e3 * float(np.median(out.control_step_s))
    ik_ms = _control_step_ms(system)
    stages = [
        ("throw\n(robots.throws)", "ground truth 1 kHz"),
        ("mocap sensor\n(MocapSensor)", f"{s.sensor_rate:.0f} Hz, 1 mm / 0.5°"),
        ("tracker: EKF\n(FlightTracker)", f"{s.sensor_rate:.0f} Hz"),
        ("prediction\n(FlightDynamics,\nESN)", f"{s.pred_dt * 1e3:.0f} ms steps"),
        ("catch planner\n(CatchPlanner)", f"{s.n_candidates} candidates"),
        ("grasp choice\n(CatchChoice)", "palm test, IK check"),
        ("coupled timed DS\n(TimedReach,\nCoupledDS)", f"{1 / s.dt:.0f} Hz, {ds_ms:.3f} ms"),
        ("DLS IK\n(robots.ik)", f"{1 / s.dt:.0f} Hz, {ik_ms:.3f} ms"),
        ("Drake plant\n(inverse\ndynamics)", f"{1 / s.dt:.0f} Hz, {out.real_time_factor:.2f}× RT"),
    ]
    n_sensor = 6   # the stages at the sensor rate (the rest run at the control rate)
    fig, ax = plt.subplots(figsize=(16.5, 3.6))
    w, h, gap = 1.7, 1.0, 0.25
    for i, (name, rate) in enumerate(stages):
        x = i * (w + gap)
        colour = "#dde8f5" if i < n_sensor else "#f5e3dd"
        ax.add_patch(FancyBboxPatch((x, 0), w, h, boxstyle="round,pad=0.03", fc=colour, ec="k"))
        ax.text(x + w / 2, h * 0.6, name, ha="center", va="center", fontsize=8)
        ax.text(x + w / 2, h * 0.18, rate, ha="center", va="center", fontsize=7, color="0.25")
        if i:
            ax.annotate("", (x, h / 2), (x - gap, h / 2), arrowprops=dict(arrowstyle="->"))
    ax.text(2.5 * (w + gap), h + 0.25, f"sensor rate: one frame (tracker + prediction + planner + choice) {frame_ms:.1f} ms median",
            ha="center", fontsize=9)
    ax.text(7 * (w + gap), h + 0.25, f"control rate {1 / s.dt:.0f} Hz (target and T replaced at {s.sensor_rate:.0f} Hz)",
            ha="center", fontsize=9)
    ax.annotate("", (1 * (w + gap) + w / 2, -0.08), ((len(stages) - 1) * (w + gap) + w / 2, -0.08),
                arrowprops=dict(arrowstyle="->", ls="--", connectionstyle="arc3,rad=-0.12"))
    ax.text(4.5 * (w + gap) + w / 2, -0.75, "the hand's and fingers' state closes the loop through the plant",
            ha="center", fontsize=8)
    ax.set_xlim(-0.2, len(stages) * (w + gap))
    ax.set_ylim(-0.95, h + 0.5)
    ax.axis("off")
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "fig04_pipeline.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    print(f"wrote {path}")
    print(f"fig04: catching pipeline — sensor frame {frame_ms:.1f} ms, DS + fingers {ds_ms:.3f} ms, "
          f"DLS IK {ik_ms:.3f} ms, real-time factor {out.real_time_factor:.2f} ({'caught' if out.success else out.cause})")


if __name__ == "__main__":
    main()
