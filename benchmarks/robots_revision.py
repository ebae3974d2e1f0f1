"""The ``robots`` stack (plant, IK, closed-loop simulation) at an older git revision, for benchmarks.

``benchmarks/sim.py`` and ``benchmarks/ik.py`` run the current code and the code of
``robots/plant.py``, ``robots/ik.py`` and ``robots/sim.py`` at a git revision side by side in
one process. :func:`load_robots_revision` executes those three files from git history as
private modules: the old ``sim`` imports the old ``ik``, and the old ``load`` builds old
``Robot`` objects, so the whole old path (kinematics, DLS solve, controller) runs; the rest
(``robots.icub``, ``robots.models``, ``probmp``) is the current code.
"""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git_show(rev: str, path: str, root: Path = ROOT) -> str | None:
    """The text of ``path`` at git revision ``rev``, or None (no git, unknown revision or path)."""
    try:
        return subprocess.run(["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True,
                              check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None


def exec_module(name: str, src: str, origin: str) -> types.ModuleType:
    """Execute ``src`` as a new module registered under ``name`` in ``sys.modules``."""
    mod = types.ModuleType(name)
    mod.__file__ = origin
    sys.modules[name] = mod  # dataclasses look the module up
    exec(compile(src, origin, "exec"), mod.__dict__)  # noqa: S102 - this repository's own history
    return mod


def load_robots_revision(rev: str) -> types.SimpleNamespace | None:
    """``robots`` at revision ``rev``: a namespace with ``load``, ``ik`` and ``sim``, or None.

    ``load`` is the revision's ``robots.plant.load`` (old Robot objects) where that file exists
    at ``rev``, otherwise the current ``robots.load``; ``ik`` and ``sim`` are the revision's
    modules (``sim`` is None where ``robots/sim.py`` is missing at ``rev``; None is returned
    where ``robots/ik.py`` is).
    """
    ik_src = git_show(rev, "robots/ik.py")
    if ik_src is None:
        return None
    plant_src = git_show(rev, "robots/plant.py")
    if plant_src is not None:
        load = exec_module(f"robots_plant_at_{rev}", plant_src, f"<git {rev}:robots/plant.py>").load
    else:
        import robots

        load = robots.load
    ik_name = f"robots_ik_at_{rev}"
    ik = exec_module(ik_name, ik_src, f"<git {rev}:robots/ik.py>")
    sim_src = git_show(rev, "robots/sim.py")
    sim = None
    if sim_src is not None:
        sim_src = sim_src.replace("from robots.ik import", f"from {ik_name} import")
        sim = exec_module(f"robots_sim_at_{rev}", sim_src, f"<git {rev}:robots/sim.py>")
    return types.SimpleNamespace(load=load, ik=ik, sim=sim, revision=rev)
