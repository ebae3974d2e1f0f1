"""What the figure scripts share: their command line, matplotlib off-screen, and writing the PNG.

Each figure script is run as ``python figures/NAME.py --out DIR`` (``probmp reproduce`` runs
them all); this folder is then first on ``sys.path``, so a script imports these helpers as
``from _common import figure_parser, pyplot, save``. Files starting with ``_`` are not figures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["figure_parser", "search_figure_arguments", "pyplot", "save", "handwriting_for_figure"]


def figure_parser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the ``--out DIR`` option every figure script takes.

    Parameters
    ----------
    description : str
        The first line of the script's docstring, usually.

    Returns
    -------
    argparse.ArgumentParser
        Add the script's own options to it.
    """
    parser = argparse.ArgumentParser(description=description.strip().split("\n")[0])
    parser.add_argument("--out", default="probmp-figures", help="output folder (default: ./probmp-figures)")
    return parser


def search_figure_arguments(description: str, settings_class, argv=None):
    """Command line of a policy-search figure: ``--out``, ``--episodes N`` (the search budget per
    method) and ``--seed K``; and the experiment's settings for the mode.

    Parameters
    ----------
    description : str
    settings_class : class with ``for_mode(quick)``
        The experiment's settings dataclass (a ``max_episodes`` field), e.g.
        :class:`probmp.experiments.viapoint.ViaPointSettings`.
    argv : list of str or None

    Returns
    -------
    args : argparse.Namespace
    settings : settings_class
        ``settings_class.for_mode(quick_mode())``, with ``max_episodes`` replaced by ``--episodes``.
    """
    import dataclasses

    from probmp import quick_mode

    parser = figure_parser(description)
    parser.add_argument("--episodes", type=int, default=None, help="search budget per method")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    settings = settings_class.for_mode(quick_mode())
    if args.episodes is not None:
        settings = dataclasses.replace(settings, max_episodes=args.episodes)
    return args, settings


def pyplot():
    """``matplotlib.pyplot`` on the off-screen Agg backend (a figure script never opens a window)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, out, name: str, dpi: int = 120) -> Path:
    """Write ``fig`` to ``out/name.png``, close it and print the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    out : str or Path
        The output folder (made if missing).
    name : str
        The figure's name, the script's name without ``.py``.
    dpi : int

    Returns
    -------
    Path
        The PNG written.
    """
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")
    return path


def handwriting_for_figure():
    """The handwriting data (LASA where found, else the embedded set), described on stdout.

    Raises when ``PROBMP_REQUIRE_DATA=1`` and LASA is missing (:func:`ds.datasets.handwriting_data`).
    """
    from ds.datasets import handwriting_data

    data = handwriting_data()
    print(data.describe(), flush=True)
    if data.is_embedded:
        print(f"(why: {data.reason})", flush=True)
    return data
