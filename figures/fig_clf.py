"""CLFDS against SEDS and plain GMR on BendedLine, DoubleBendedLine, Leaf_1 and Leaf_2 (issue 22).

For each shape, one row of three streamplots: SEDS (:class:`ds.seds.SEDS`, defaults),
the CLF-stabilized GMR (:class:`ds.clf.CLFDS`, defaults) and the plain GMR that CLFDS
stabilizes (``CLFDS.gmr``: the same mixture without the command), with the 7
demonstrations (dashed) and the target. Protocol of ``benchmarks/lasa.py``: every 2nd
sample, trained on demonstrations 1–4, tested on 5–7; each panel's title gives the
model's test velocity RMSE (:func:`ds.metrics.velocity_rmse`). Prints per shape the
three test RMSEs and the fit times; the last line summarises.

Where the LASA data is not found, the figure runs on the embedded handwriting-like
shapes (:mod:`ds.datasets.embedded`: its single-pattern shapes Arc, Hook, Wave, Corner
instead) and says so in its output (``embedded default: ...``), its title and its
summary line. With ``PROBMP_REQUIRE_DATA=1`` it fails instead.

Usage::

    python figures/fig_clf.py --out DIR       # the 4 shapes
    PROBMP_QUICK=1 python figures/fig_clf.py  # 2 shapes, coarser grid
"""

from __future__ import annotations

import time

import numpy as np

from _common import figure_parser, handwriting_for_figure, pyplot, save
from probmp import quick_mode

SHAPES = ["BendedLine", "DoubleBendedLine", "Leaf_1", "Leaf_2"]
EMBEDDED_SHAPES = ["Arc", "Hook", "Wave", "Corner"]
QUICK_SHAPES = ["BendedLine", "Leaf_1"]
QUICK_EMBEDDED_SHAPES = ["Arc", "Wave"]
MODELS = ("SEDS", "CLFDS", "GMR")


def main(argv=None):
    parser = figure_parser("CLFDS, SEDS and GMR streamplots on LASA shapes")
    parser.add_argument("--shapes", nargs="*", default=None)
    args = parser.parse_args(argv)
    quick = quick_mode()
    data = handwriting_for_figure()  # LASA where found, else the embedded set; raises if PROBMP_REQUIRE_DATA=1
    plt = pyplot()

    from ds.clf import CLFDS
    from ds.metrics import velocity_rmse
    from ds.plotting import demo_extent, streamplot
    from ds.seds import SEDS

    if args.shapes:
        names = args.shapes
    elif data.is_embedded:
        names = QUICK_EMBEDDED_SHAPES if quick else EMBEDDED_SHAPES
    else:
        names = QUICK_SHAPES if quick else SHAPES
    n_grid = 30 if quick else 50
    fig, axes = plt.subplots(len(names), 3, figsize=(9.0, 3.0 * len(names)), squeeze=False)
    rows = []
    for ax_row, name in zip(axes, names):
        shape = data.load(name)
        X = [p[::2] for p in shape.positions]
        V = [v[::2] for v in shape.velocities]
        dt = 2 * float(shape.dt)
        train, test = [0, 1, 2, 3], [4, 5, 6]
        Xtr, Vtr = [X[i] for i in train], [V[i] for i in train]
        xs, vs = np.concatenate([X[i] for i in test]), np.concatenate([V[i] for i in test])
        t0 = time.perf_counter()
        seds = SEDS(random_state=0).fit(Xtr, Vtr)
        t_seds = time.perf_counter() - t0
        t0 = time.perf_counter()
        clf = CLFDS(random_state=0).fit(Xtr, Vtr, dt=dt)
        t_clf = time.perf_counter() - t0
        fields = {"SEDS": seds.predict, "CLFDS": clf.predict, "GMR": clf.gmr}
        rmse = {m: velocity_rmse(fields[m](xs), vs) for m in MODELS}
        extent = demo_extent(X, 0.15)
        for ax, m in zip(ax_row, MODELS):
            streamplot(fields[m], extent, demos=X, target=clf.target_, ax=ax, density=0.8, n_grid=n_grid)
            ax.set_title(f"{name}: {m}  test RMSE {rmse[m]:.2f}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
        rows.append((name, rmse, t_seds, t_clf))
        print(f"{name:18s} test RMSE  SEDS {rmse['SEDS']:6.2f}  CLFDS {rmse['CLFDS']:6.2f}  "
              f"GMR {rmse['GMR']:6.2f}   fit SEDS {t_seds:.2f} s, CLFDS {t_clf:.2f} s", flush=True)
    fig.suptitle(f"SEDS, CLFDS and GMR on {data.label}"
                 + ("  (LASA data not found: embedded shapes instead of BendedLine, DoubleBendedLine, "
                    "Leaf_1, Leaf_2; set PROBMP_LASA_DIR)" if data.is_embedded else ""), fontsize=9)
    fig.tight_layout()
    save(fig, args.out, "fig_clf", dpi=110)
    mean = {m: float(np.mean([r[1][m] for r in rows])) for m in MODELS}
    print(f"fig_clf: {len(rows)} shapes, mean test RMSE SEDS {mean['SEDS']:.2f}, CLFDS {mean['CLFDS']:.2f}, "
          f"GMR {mean['GMR']:.2f}; CLFDS below SEDS on {sum(r[1]['CLFDS'] < r[1]['SEDS'] for r in rows)}/"
          f"{len(rows)}; data: {data.label}")


if __name__ == "__main__":
    main()
