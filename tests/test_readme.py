"""Every Python example of README.md runs (issue 11, item 9: "every example runs").

Each ```python block is executed on its own (a fresh namespace, as a reader pastes it) in a
temporary working directory, so files it writes (``io.save(...)``) land there. A block that
reads the LASA data (``load_lasa``) is marked ``lasa`` and skips, saying why, where the data is
absent (tests/conftest.py); a block using ``robots`` is marked ``robots`` and runs where drake
and icub-models are installed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks():
    """(id, first line number, source) of every ```python block, named by its heading."""
    text = README.read_text()
    heading = "top"
    out = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        if line.strip() == "```python":
            start = i + 1
            j = start
            while j < len(lines) and lines[j].strip() != "```":
                j += 1
            assert j < len(lines), f"README.md:{i + 1}: unterminated ```python block"
            slug = re.sub(r"[^a-z0-9]+", "-", heading.lower()).strip("-")[:40]
            out.append((f"L{start + 1}-{slug}", start + 1, "\n".join(lines[start:j]) + "\n"))
            i = j
        i += 1
    return out


BLOCKS = _blocks()


def _marks(source):
    marks = []
    if "load_lasa" in source:
        marks.append(pytest.mark.lasa)
    if re.search(r"^\s*(import robots|from robots\b)", source, re.M):
        marks.append(pytest.mark.robots)
    return marks


def test_the_readme_has_python_examples():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("line, source", [pytest.param(line, src, id=bid, marks=_marks(src))
                                          for bid, line, src in BLOCKS])
def test_readme_example_runs(line, source, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # compiled with the README's line numbers, so a traceback points into README.md
    code = compile("\n" * (line - 1) + source, str(README), "exec")
    exec(code, {"__name__": "__readme__"})
