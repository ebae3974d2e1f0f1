"""Figure 1 of the report: the activation φ(α) of Eq. 7 for several τ.

Uses the corrected, continuous φ of ARCHITECTURE.md (``ds.stabilizer.activation``):
φ = 1 for α > 0, ½(1 + cos τα) on [−π/τ, 0], 0 below −π/τ. Prints φ at a few α, the
largest jump of φ across 0 and −π/τ (continuity check) and whether φ is monotone.

Run: ``python figures/fig01_activation.py --out DIR`` (writes DIR/fig01_activation.png).
"""

from __future__ import annotations


import numpy as np

from ds.stabilizer import activation
from _common import figure_parser, pyplot, save

TAUS = (1.0, 2.0, 5.0, 10.0)


def measure(taus=TAUS, eps=1e-9):
    """Numbers of the figure: φ at a few α, continuity jumps, monotonicity."""
    rows = []
    max_jump = 0.0
    monotone = True
    for tau in taus:
        edge = -np.pi / tau
        jumps = [abs(activation(p + eps, tau) - activation(p - eps, tau)) for p in (0.0, edge)]
        max_jump = max(max_jump, *jumps)
        grid = np.linspace(-4.0, 1.0, 20001)
        monotone &= bool(np.all(np.diff(activation(grid, tau)) >= 0))
        rows.append((tau, [activation(a, tau) for a in (-2.0, edge / 2, -0.1, 0.0, 0.5)], jumps))
    return rows, max_jump, monotone


def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)

    plt = pyplot()

    rows, max_jump, monotone = measure()
    print("tau  phi(-2)  phi(-pi/(2tau))  phi(-0.1)  phi(0)  phi(0.5)  jump@0  jump@-pi/tau")
    for tau, vals, jumps in rows:
        print(f"{tau:4.1f}  " + "  ".join(f"{v:7.4f}" for v in vals) + f"  {jumps[0]:.1e}  {jumps[1]:.1e}")

    fig, ax = plt.subplots(figsize=(5, 3.2))
    alpha = np.linspace(-3.5, 1.0, 1000)
    for tau in TAUS:
        ax.plot(alpha, activation(alpha, tau), label=f"τ = {tau:g}")
    ax.set_xlabel("α")
    ax.set_ylabel("φ(α)")
    ax.set_title("Activation φ of the stabilizing command (Eq. 7)", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, args.out, "fig01_activation", dpi=120)
    print(f"fig01_activation: taus={list(TAUS)}, max jump at 0 and -pi/tau = {max_jump:.1e}, "
          f"range [0, 1], monotone={monotone}")


if __name__ == "__main__":
    main()
