"""The ``probmp`` command line: ``probmp reproduce`` regenerates every figure.

Each script under the repository's ``figures/`` folder is run in its own Python
process as ``python figures/NAME.py --out DIR``; it writes ``DIR/NAME.png`` and
prints its numbers, the last line being a one-line summary. ``reproduce`` stores
each script's full output in ``DIR/NAME.txt`` and the summaries in
``DIR/summary.txt``, shows a progress bar, and exits non-zero if any script failed.
Set ``PROBMP_QUICK=1`` for the small settings used in CI.

A script that had to run on an embedded default instead of external data (the LASA
figure without the LASA data) prints a line starting with
:data:`EMBEDDED_DEFAULT_PREFIX` that says so and how to get the real data; such a figure
still counts as written, and its line in ``summary.txt`` carries that note. With
``--require-data`` the scripts see ``PROBMP_REQUIRE_DATA=1`` (:data:`REQUIRE_DATA_ENV`)
and raise instead of falling back, and a figure that still reports an embedded default
counts as failed.

``--jobs N`` runs the scripts on N local processes and ``--scheduler ADDRESS`` on a Dask
cluster (:mod:`probmp.parallel`); each script runs in a fresh folder wherever it runs, and
its files come back to ``DIR`` here (the workers need the same checkout at the same path).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from probmp.parallel import add_parallel_arguments

__all__ = ["main", "find_figure_scripts", "embedded_default_note", "EMBEDDED_DEFAULT_PREFIX", "REQUIRE_DATA_ENV"]

#: A figure script's output line starting with this says it ran on an embedded default.
EMBEDDED_DEFAULT_PREFIX = "embedded default:"
#: Environment variable asking figure scripts and notebooks for the real data (no fallback).
REQUIRE_DATA_ENV = "PROBMP_REQUIRE_DATA"

_REPO_ROOT = Path(__file__).resolve().parents[1]


def find_figure_scripts(folder: Path, only: list[str] | None = None) -> list[Path]:
    """The figure scripts in ``folder`` (sorted), optionally only those named in ``only``."""
    if not folder.is_dir():
        raise FileNotFoundError(
            f"no figures folder at {folder}: run probmp from a clone of the repository "
            "(pip install -e .) or pass --figures PATH")
    scripts = sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))
    if only:
        known = {p.stem: p for p in scripts}
        unknown = [name for name in only if name not in known]
        if unknown:
            raise ValueError(f"only names unknown figure(s) {unknown}; available: {sorted(known)}")
        scripts = [known[name] for name in only]
    return scripts


def embedded_default_note(stdout: str) -> str | None:
    """The first line of a script's output that starts with :data:`EMBEDDED_DEFAULT_PREFIX`
    (stripped), or ``None`` if the script ran on the real data."""
    if not isinstance(stdout, str):
        raise TypeError(f"stdout must be a str (a script's output), got {type(stdout).__name__}")
    for line in stdout.splitlines():
        if line.strip().startswith(EMBEDDED_DEFAULT_PREFIX):
            return line.strip()
    return None


def _run_one(script: Path, out: Path, timeout: float, env: dict) -> tuple[bool, str, str | None, float]:
    """Run one script: (ok, summary, embedded-default note or None, seconds)."""
    start = time.perf_counter()
    note = None
    try:
        proc = subprocess.run([sys.executable, str(script), "--out", str(out)], capture_output=True,
                              text=True, timeout=timeout, env=env)
        ok, text = proc.returncode == 0, proc.stdout + (f"\n[stderr]\n{proc.stderr}" if proc.stderr else "")
        lines = [line for line in proc.stdout.splitlines() if line.strip()]
        summary = lines[-1] if ok and lines else f"FAILED (exit {proc.returncode}): " + (proc.stderr.strip().splitlines() or ["no output"])[-1]
        note = embedded_default_note(proc.stdout) if ok else None
    except subprocess.TimeoutExpired as exc:
        ok, text, summary = False, f"{exc.stdout or ''}\n[timeout]", f"FAILED: timed out after {timeout:.0f} s"
    (out / f"{script.stem}.txt").write_text(text)
    return ok, summary, note, time.perf_counter() - start


def figure_job(script: str, timeout: float, env_overrides: dict) -> dict:
    """Run one figure script in a fresh folder (in whichever process or worker runs the job).

    Returns ``ok``, ``summary``, ``note``, ``seconds`` and ``files`` (name -> bytes of what the
    script wrote, its output text included), so that the caller writes them into its own
    output folder even when the job ran on another machine.
    """
    import tempfile

    with tempfile.TemporaryDirectory(prefix="probmp-figure-") as tmp:
        folder = Path(tmp)
        ok, summary, note, seconds = _run_one(Path(script), folder, timeout, {**os.environ, **env_overrides})
        files = {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}
    return {"ok": ok, "summary": summary, "note": note, "seconds": seconds, "files": files}


def _summary_line(name: str, summary: str) -> str:
    """``name: summary``, unless the script's summary already starts with its name."""
    return summary if summary.split(":", 1)[0].split()[-1:] == [name] else f"{name}: {summary}"


def reproduce(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from probmp.parallel import Job, parallel_options, run_jobs

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scripts = find_figure_scripts(Path(args.figures), args.only)
    if args.quick:
        os.environ["PROBMP_QUICK"] = "1"
    overrides = {"MPLBACKEND": "Agg"}
    if os.environ.get("PROBMP_QUICK"):
        overrides["PROBMP_QUICK"] = os.environ["PROBMP_QUICK"]
    require_data = args.require_data or os.environ.get(REQUIRE_DATA_ENV, "0") not in ("", "0")
    if require_data:
        overrides[REQUIRE_DATA_ENV] = "1"
    results = []

    def report(index, job, res):
        name, ok, summary, note = scripts[index].stem, res["ok"], res["summary"], res["note"]
        for fname, data in res["files"].items():
            (out / fname).parent.mkdir(parents=True, exist_ok=True)
            (out / fname).write_bytes(data)
        if note is not None and require_data:
            ok, summary = False, f"FAILED: ran on an embedded default although --require-data was given ({note})"
            note = None
        results.append((index, name, ok, summary, note, res["seconds"]))
        status = "ERR" if not ok else ("ok*" if note else "ok ")
        tqdm.write(f"{status} {name} ({res['seconds']:.1f} s): {summary}" + (f"  [{note}]" if note else ""),
                   file=sys.stdout)

    jobs = [Job(p.stem, (str(p), args.timeout, overrides)) for p in scripts]
    run_jobs(figure_job, jobs, desc="figures", on_result=report, **parallel_options(args))
    results = [r[1:] for r in sorted(results)]  # the scripts' order, whatever order they finished in
    (out / "summary.txt").write_text("".join(
        _summary_line(name, summary) + (f"  [{note}]" if note else "") + "\n" for name, _, summary, note, _ in results))
    failed = [name for name, ok, _, _, _ in results if not ok]
    embedded = [name for name, ok, _, note, _ in results if ok and note]
    print(f"{len(results) - len(failed)}/{len(results)} figures written to {out}/"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    if embedded:
        notes = dict.fromkeys(note for _, ok, _, note, _ in results if ok and note)
        print(f"{len(embedded)} of them ran on an embedded default, not on the real data "
              f"({', '.join(embedded)}): " + " / ".join(n[len(EMBEDDED_DEFAULT_PREFIX):].strip() for n in notes))
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    if argv is not None and (isinstance(argv, (str, bytes)) or not isinstance(argv, (list, tuple))
                             or not all(isinstance(a, str) for a in argv)):
        raise TypeError(f"argv must be None or a list of str, got {type(argv).__name__} {argv!r:.60}")
    parser = argparse.ArgumentParser(prog="probmp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run every figure script, writing PNGs and summaries")
    rep.add_argument("--out", default="probmp-figures", help="output folder (default: ./probmp-figures)")
    rep.add_argument("--figures", default=str(_REPO_ROOT / "figures"), help="folder of figure scripts")
    rep.add_argument("--only", nargs="+", metavar="NAME", help="run only these figures (script names without .py)")
    rep.add_argument("--quick", action="store_true", help="small settings (same as PROBMP_QUICK=1)")
    rep.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed per figure")
    rep.add_argument("--require-data", action="store_true",
                     help=f"fail a figure instead of running it on an embedded default where its data "
                          f"(LASA: PROBMP_LASA_DIR) is missing; sets {REQUIRE_DATA_ENV}=1 for the scripts")
    add_parallel_arguments(rep, compare=False)
    args = parser.parse_args(argv)
    try:
        return reproduce(args)
    except (FileNotFoundError, ValueError, ConnectionError, ImportError) as exc:
        parser.error(str(exc))
    return 2


if __name__ == "__main__":
    sys.exit(main())
