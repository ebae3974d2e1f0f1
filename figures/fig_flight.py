"""Flight prediction of a thrown hammer: predicted vs actual grasp-point trajectories and
the prediction error vs horizon of every model (report section 1.2.1).

Left: one hammer throw seen by a 120 Hz mocap with 30 % dropped frames and 2 % outliers,
tracked by the factor-graph EKF; from the filtered state at 0.15 s each model predicts
0.8 s ahead. Right: median grasp-point error vs horizon over several test throws.

The settings (models, regressor options, numbers of throws, sensor faults, horizons) are
:mod:`ds.flight.experiment`'s, shared with the benchmark and the notebook.

Usage: ``python figures/fig_flight.py [--out DIR]`` (``PROBMP_QUICK=1``: small datasets).
"""

from __future__ import annotations


import numpy as np

from ds.flight import evaluate_predictions
from ds.flight.experiment import DIRTY_SENSOR, DT, DURATION, HORIZONS, LEARNED, MODELS, fit_models, n_throws
from robots.throws import MocapSensor, make_dataset
from probmp import quick_mode
from _common import figure_parser, pyplot, save

COLORS = {"ballistic": "tab:gray", "drag": "tab:brown", "gmr": "tab:blue", "gpr": "tab:purple",
          "svr": "tab:olive", "lwpr": "tab:orange", "esn": "tab:green"}


def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    quick = quick_mode()
    n_train, n_test = n_throws(quick)
    _, train = make_dataset("hammer", n_train, duration=DURATION, random_state=0)
    test_throws, test_meas = make_dataset("hammer", n_test, duration=DURATION, random_state=1,
                                          sensor=MocapSensor(**DIRTY_SENSOR))
    models, _ = fit_models(train, MODELS, quick, random_state=0)
    ev = evaluate_predictions(models, models["esn"], test_throws, test_meas, HORIZONS, dt=DT, first_frame=12, frame_stride=4)
    med = {m: np.median(ev["position"][m], axis=0) for m in models}

    plt = pyplot()

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.3))
    # one throw, the start frame at 0.15 s
    k = next(i for i, (j, f) in enumerate(ev["starts"]) if j == 0 and f >= 18)
    j, f = ev["starts"][k]
    th, meas = test_throws[j], test_meas[j]
    ax0.plot(th.position[:, 0], th.position[:, 2], "k-", lw=2, label="actual grasp point")
    ok = meas.valid & ~meas.outlier
    ax0.plot(meas.position[ok, 0], meas.position[ok, 2], ".", color="0.6", ms=3, label="mocap frames")
    bad = meas.outlier
    if bad.any():
        ax0.plot(meas.position[bad, 0], meas.position[bad, 2], "rx", ms=6, label="outliers")
    for m in ("ballistic", "drag", "gmr", "esn"):
        p = ev["predictions"][m][k]
        wide = m == "ballistic"  # drawn wide: the fitted drag of a hammer is ~0, so "drag" lies on top
        ax0.plot(p[:, 0], p[:, 2], "-" if wide else "--", color=COLORS[m], lw=4 if wide else 1.5,
                 alpha=0.5 if wide else 1.0, label=f"{m} prediction")
    ax0.plot(*th.position[f, [0, 2]], "ko", ms=6)
    ax0.set_xlabel("x [m]")
    ax0.set_ylabel("z [m]")
    ax0.set_title(f"hammer: 0.8 s predictions from the EKF state at t = {meas.t[f]:.2f} s")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.legend(fontsize=7, loc="lower left")
    for m in models:
        wide = m == "ballistic"
        ax1.plot(HORIZONS, med[m], "o-", color=COLORS[m], lw=4 if wide else 1.5, alpha=0.5 if wide else 1.0,
                 ms=9 if wide else 5, label=m)
    ax1.set_yscale("log")
    ax1.set_xlabel("prediction horizon [s]")
    ax1.set_ylabel("median grasp-point error [m]")
    ax1.set_title(f"hammer, {len(ev['starts'])} predictions, 30 % drops + 2 % outliers")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    fig.tight_layout()
    save(fig, args.out, "fig_flight", dpi=120)

    print(f"hammer: {n_train} training throws, {n_test} test throws (30% dropped frames, 2% outliers), {len(ev['starts'])} predictions")
    print("median grasp-point error [m] per horizon " + " ".join(f"{h:.1f}s" for h in HORIZONS))
    for m in models:
        print(f"  {m:9s} " + " ".join(f"{e:.3f}" for e in med[m]))
    i5 = HORIZONS.index(0.5)
    best = min(LEARNED, key=lambda m: med[m][i5])
    ratio = med["ballistic"][i5] / med[best][i5]
    print(f"fig_flight: hammer 0.5 s grasp-point error: gravity-only {med['ballistic'][i5]:.3f} m, "
          f"drag {med['drag'][i5]:.3f} m, best learned {best} {med[best][i5]:.3f} m ({ratio:.1f}x better)")


if __name__ == "__main__":
    main()
