"""Every command and code block of README.md and docs/*.md runs, and shows what it prints.

Rules (also in docs/index.md, "Examples in these pages are tested"):

* ```` ```bash ```` blocks: every ``contband ...`` command (``\\`` continues a line;
  ``&&`` and ``;`` separate commands) runs in-process and must end with exit code 0.
  Other commands (``pip``, ``pytest``, ``python studies/...``) are what CI runs itself or
  have their own smoke tests, and are not run here.
* plain ```` ``` ```` blocks whose lines start with ``$ contband``: transcripts. Each
  command runs in a subprocess; every shown output line (``...`` lines excepted) must
  appear in its output in order, with the run time ``in 0.13 s`` ignored and numbers equal
  to the shown precision (see :func:`numbers_match`).
* ```` ```python ```` blocks run in order, in one namespace per page, in a fresh
  directory. A line ``print(...)  # 1.0786 [0.0938, 0.0428]`` (a comment that starts with
  a number, ``[``, ``(`` or ``-``) must print those numbers.
* ```` ```text ```` blocks and MyST directives (```` ```{toctree} ````) are not run.
* An HTML comment on the line before a block changes that: ``<!-- docs-test: skip REASON -->``
  does not run it, ``<!-- docs-test: max-points=N -->`` appends ``--max-points N`` to each
  continuation command of a bash block (the smaller run may then end at the point limit).

All pages run in about 40 s on 2 cores (measured at merge time; most of it the band); the
slow ones (:data:`SLOW_PAGES`) run with ``pytest -m slow``.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
CONTINUATION = ("backbone", "response", "sweep")
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
       "MPLBACKEND": "Agg"}

_FENCE = re.compile(r"^```([^`\s]*)(?:\s.*)?$")
_MARK = re.compile(r"<!--\s*docs-test:\s*(.*?)\s*-->")
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:\.\.\.)?")


def blocks(page: Path):
    """``(language, first line number, text, marker)`` of every fenced block of ``page``."""
    lines = page.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        prev = next((ln for ln in reversed(lines[:i]) if ln.strip()), "")
        mark = _MARK.search(prev)
        out.append((m.group(1), i + 1, "\n".join(lines[i + 1:j]), mark.group(1) if mark else ""))
        i = j + 1
    return out


def commands(text: str) -> list[str]:
    """Shell command lines of a block, with ``\\`` continuations joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    out = []
    for line in joined.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        for part in re.split(r"\s*(?:&&|;)\s*", line):
            if part:
                out.append(part)
    return out


def _unit(token: str) -> float:
    """One unit in the last shown digit of ``token`` (``0.0938`` -> 1e-4, ``1.`` -> 1)."""
    t = token.rstrip(".") if token.endswith("...") else token
    mant, _, exp = t.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (-decimals + (int(exp) if exp else 0))


def numbers_match(shown: str, actual: str) -> bool:
    """The numbers of ``shown`` are those of ``actual`` to the precision shown.

    A shown number is the actual one rounded (within half a unit of its last digit:
    ``0.0938``) or truncated (``1.0786...``: within one unit); a shown number below
    ``1e-6`` in scientific notation is an error measure, and the actual one must not
    exceed ten times it.
    """
    want = _NUMBER.findall(shown)
    got = [float(t) for t in _NUMBER.findall(actual)]
    if len(want) != len(got):
        return False
    for w, g in zip(want, got):
        value = float(w.removesuffix("..."))
        if "e" in w.lower() and abs(value) < 1e-6:
            if abs(g) > 10 * abs(value):
                return False
        elif abs(g - value) > _unit(w) * (1.0 if w.endswith("...") else 0.5) * (1 + 1e-9):
            return False
    return True


def _norm(line: str) -> str:
    return re.sub(r" in [0-9.]+ s ", " in _ s ", " ".join(line.split()))


def _lines_match(shown: str, actual: str) -> bool:
    a, b = _norm(shown), _norm(actual)
    if a == b:
        return True
    # the same words, and the numbers to the shown precision
    return (re.sub(_NUMBER, "#", a) == re.sub(_NUMBER, "#", b)) and numbers_match(a, b)


def check_transcript(text: str, cwd: Path) -> None:
    """Run each ``$ contband ...`` and find its shown output lines, in order."""
    parts = re.split(r"^\$ ", text, flags=re.M)
    for part in parts[1:]:
        head, *shown = part.split("\n")
        cmd = re.sub(r"\\\n\s*", " ", head)
        while cmd.endswith("\\") and shown:  # a continued command line
            cmd = cmd[:-1] + " " + shown.pop(0).strip()
        argv = shlex.split(cmd)
        assert argv[0] == "contband"
        r = subprocess.run([sys.executable, "-m", "contband.cli", *argv[1:]], cwd=cwd, env=ENV,
                           capture_output=True, text=True, timeout=300)
        actual = (r.stderr + r.stdout).splitlines()
        pos = 0
        for line in shown:
            if not line.strip() or line.strip() in ("...", "…"):
                continue
            for k in range(pos, len(actual)):
                if _lines_match(line, actual[k]):
                    pos = k + 1
                    break
            else:
                raise AssertionError(f"shown line not in the output of '{cmd}':\n  {line}\n"
                                     f"actual output:\n" + "\n".join(actual))


_PRINT = re.compile(r"^print\((?P<args>.*)\)\s+#\s+(?P<expected>[-\d\[(].*)$")


def _checked_print(expected: str, *args, **kwargs):
    buf = io.StringIO()
    print(*args, file=buf, **kwargs)
    text = buf.getvalue()
    print(text, end="")
    assert numbers_match(expected, text), f"printed {text.strip()!r}, the page shows {expected!r}"


def python_source(text: str) -> str:
    """The block with ``print(...)  # expected`` lines turned into checked prints."""
    out = []
    for line in text.splitlines():
        m = _PRINT.match(line)
        if m:
            line = f"__docs_print__({m.group('expected')!r}, {m.group('args')})"
        out.append(line)
    return "\n".join(out)


def run_page(page: Path, workdir: Path) -> int:
    """Run every block of ``page`` in ``workdir``; return the number of blocks run."""
    from contband.cli import main

    namespace = {"__name__": "__docs__", "__docs_print__": _checked_print}
    n = 0
    for lang, line, text, mark in blocks(page):
        where = f"{page.relative_to(ROOT)}:{line}"
        if mark.startswith("skip"):
            assert len(mark.split()) > 1, f"{where}: docs-test skip needs a reason"
            continue
        if lang in ("bash", "sh", "console"):
            extra = []
            m = re.fullmatch(r"max-points=(\d+)", mark)
            if m:
                extra = ["--max-points", m.group(1)]
            for cmd in commands(text):
                argv = shlex.split(cmd)
                if argv[0] != "contband":
                    continue
                argv = argv[1:] + (extra if argv[1:2] and argv[1] in CONTINUATION else [])
                out = io.StringIO()
                with contextlib.redirect_stdout(out):
                    rc = main(argv)
                assert rc == 0 or (extra and rc == 1 and "maximum number of points"
                                   in out.getvalue()), f"{where}: '{cmd}' exited with {rc}"
            n += 1
        elif lang == "" and text.lstrip().startswith("$ contband"):
            check_transcript(text, workdir)
            n += 1
        elif lang == "python":
            code = compile(python_source(text), where, "exec")
            with contextlib.redirect_stdout(io.StringIO()):
                exec(code, namespace)  # noqa: S102 - the documented snippet itself
            n += 1
        else:  # text, or a MyST directive such as {toctree}
            assert lang in ("text", "") or lang.startswith("{"), \
                f"{where}: unknown block language {lang!r}"
    return n


#: Pages whose examples take long (band models, whole CLI reference): `pytest -m slow`.
SLOW_PAGES = ("README.md", "cli.md", "fluid.md", "paper_results.md")


@pytest.mark.parametrize("page", [pytest.param(p, marks=pytest.mark.slow)
                                  if p.name in SLOW_PAGES else p for p in PAGES],
                         ids=[p.name for p in PAGES])
def test_page_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    run_page(page, tmp_path)


def test_every_block_is_run_or_says_why():
    n_run = 0
    for page in PAGES:
        for lang, line, text, mark in blocks(page):
            where = f"{page.relative_to(ROOT)}:{line}"
            runnable = lang in ("bash", "sh", "console", "python") or (
                lang == "" and text.lstrip().startswith("$ contband"))
            assert runnable or lang == "text" or lang.startswith("{"), \
                f"{where}: mark the block ```text or make it run"
            n_run += runnable and not mark.startswith("skip")
    assert n_run >= 20


_NAME = re.compile(r"`(?:contband|cb)\.([A-Za-z_][\w.]*)")


def _resolve(dotted: str):
    parts = dotted.split(".")
    obj = importlib.import_module("contband")
    path = "contband"
    for p in parts:
        if hasattr(obj, p):
            obj = getattr(obj, p)
        else:
            path = f"{path}.{p}"
            obj = importlib.import_module(path)
        if isinstance(obj, type(importlib)):
            path = obj.__name__
    return obj


def test_every_named_api_exists():
    """``contband.X`` and ``cb.X`` named in the pages exist (e.g. ``contband.BandInAir``)."""
    missing = []
    for page in PAGES:
        for name in _NAME.findall(page.read_text()):
            name = name.rstrip(".")
            try:
                _resolve(name)
            except (AttributeError, ImportError):
                missing.append(f"{page.name}: contband.{name}")
    assert not missing, missing


def test_parameter_lists_in_the_cli_page_are_complete():
    """docs/cli.md lists the continuable parameters of string and duffing (k2 included)."""
    import contband as cb

    text = (ROOT / "docs" / "cli.md").read_text()
    for model, cls in (("string", cb.VacuumString), ("duffing", cb.Duffing)):
        m = re.search(rf"`{model}`: ([a-z0-9_, ]+)", text)
        assert m, model
        assert [s.strip() for s in m.group(1).split(",")] == list(cls.continuable)


def test_the_number_rule():
    assert numbers_match("[0.0938, 0.0428]", "[0.09383, 0.04276]")
    assert not numbers_match("[0.0938, 0.0428]", "[0.0939, 0.0428]")
    assert not numbers_match("6", "5") and not numbers_match("0.232825", "0.232824")
    assert numbers_match("24 1.0786... 0.733...", "24 1.07869 0.7339")
    assert numbers_match("9.3e-11", "4.1e-10") and not numbers_match("9.3e-11", "2e-9")
    assert not numbers_match("1 2", "1")
