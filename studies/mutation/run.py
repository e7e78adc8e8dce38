"""Mutation check of the core: plant one bug at a time and see which test catches it.

Each mutation in ``mutations.py`` replaces an exact text of one library file by a
plausible bug (a sign slip, an off-by-one in a harmonic index, a dropped factor, the
wrong branch of a condition, writes in the wrong order). For each mutation this script

1. copies the repository (tracked and untracked files, no ``__pycache__``) into a
   temporary folder once, so the working tree is never modified;
2. writes the mutated file into the copy (the original text must occur exactly once,
   else the script stops: the list is out of date with the code);
3. runs the mutation's tests there (``pytest -x``, the default suite: ``-m "not slow"``),
   with the copy first on ``PYTHONPATH`` and no bytecode caches (a same-size edit
   within one second could otherwise reuse a stale ``.pyc``);
4. restores the file and records the first failing test, or "survived";
5. at the end runs each test that caught a mutation on the unmutated copy: one that
   fails there too caught nothing (the row says so).

Usage (from the repository root; run it under ``nice`` on a shared machine)::

    nice -n 10 python studies/mutation/run.py                # every mutation
    nice -n 10 python studies/mutation/run.py -k archive     # mutations whose id matches
    nice -n 10 python studies/mutation/run.py --suite        # survivors: the whole default suite

It prints a table (mutation, caught by which test or SURVIVED) and keeps the table of
every mutation in ``studies/mutation/output/results.md``: a run with ``-k`` replaces the
rows of the mutations it ran (``results.json`` holds the rows; a mutation not run yet
shows as such). The exit status is 1 if a mutation survived.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutations import MUTATIONS, Mutation  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent / "output"
FAILED = re.compile(r"^(FAILED|ERROR) (\S+)")


def repository_files() -> list[str]:
    """Tracked and untracked (not ignored) files of the repository."""
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def make_copy(dest: Path) -> None:
    """Copy the repository into ``dest`` (no caches, no build artefacts)."""
    for rel in repository_files():
        if "__pycache__" in rel:
            continue
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target)


def check_texts(mutations: list[Mutation]) -> None:
    """Stop loudly if an original text is missing or ambiguous (the list is out of date)."""
    bad = []
    for m in mutations:
        text = (ROOT / m.file).read_text()
        n = text.count(m.original)
        if n != 1:
            bad.append(f"{m.id}: the original text occurs {n} times in {m.file}: "
                       f"{m.original!r}")
        if m.original == m.mutated:
            bad.append(f"{m.id}: the mutation changes nothing")
    ids = [m.id for m in mutations]
    bad += [f"duplicate id {i}" for i in sorted({i for i in ids if ids.count(i) > 1})]
    if bad:
        raise SystemExit("mutation list out of date:\n  " + "\n  ".join(bad))


def environment(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def check_isolation(copy: Path, env: dict[str, str]) -> None:
    """The copy's contband is the one imported (not the editable install of the tree)."""
    out = subprocess.run([sys.executable, "-c", "import contband; print(contband.__file__)"],
                         cwd=copy, env=env, capture_output=True, text=True, check=True)
    where = Path(out.stdout.strip()).resolve()
    if copy.resolve() not in where.parents:
        raise SystemExit(f"the copy is not imported: contband comes from {where}")


def run_tests(copy: Path, env: dict[str, str], tests: list[str], timeout: float):
    """Run ``tests`` in the copy; ``(first failing test or None, seconds, note)``."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-rfE",
           "-m", "not slow", "--no-header", *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return "TIMEOUT", time.perf_counter() - t0, f"no result within {timeout:.0f} s"
    dt = time.perf_counter() - t0
    for line in proc.stdout.splitlines():
        m = FAILED.match(line)
        if m:
            return m.group(2), dt, ""
    if proc.returncode == 0:
        return None, dt, ""
    if proc.returncode == 5:
        raise SystemExit(f"no tests collected by {tests}:\n{proc.stdout[-2000:]}")
    tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
    return f"pytest exit {proc.returncode}", dt, " / ".join(tail)


def apply(copy: Path, m: Mutation) -> str:
    """Write the mutated file into the copy; return the original text to restore."""
    path = copy / m.file
    text = path.read_text()
    path.write_text(text.replace(m.original, m.mutated, 1))
    return text


def table(rows) -> str:
    lines = ["| # | mutation | file | caught by | s |", "|---|---|---|---|---|"]
    for i, (m, caught, dt, note) in enumerate(rows, 1):
        if caught == NOT_RUN:
            where, dt = "not run yet", math.nan
        else:
            where = f"`{caught}`" if caught else (f"survives, harmless: {m.harmless}"
                                                   if m.harmless else "**SURVIVED**")
        if note:
            where += f" ({note})"
        lines.append(f"| {i} | `{m.id}`: {m.why} | {m.file.removeprefix('contband/')} | "
                     f"{where} | {dt:.0f} |")
    return "\n".join(lines)


NOT_RUN = "\0not run"


def merged(rows) -> list:
    """Every mutation's row: those of this run, the others from the kept results."""
    path = OUT / "results.json"
    kept = json.loads(path.read_text()) if path.exists() else {}
    kept.update({m.id: [caught, dt, note] for m, caught, dt, note in rows})
    path.write_text(json.dumps(kept, indent=1) + "\n")
    return [(m, *kept.get(m.id, [NOT_RUN, math.nan, ""])) for m in MUTATIONS]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", default="", help="run only mutations whose id contains one of these "
                                            "comma-separated texts")
    ap.add_argument("--suite", action="store_true",
                    help="run the whole default suite on mutations the listed tests miss")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per pytest run")
    ap.add_argument("--list", action="store_true", help="list the mutations and stop")
    args = ap.parse_args(argv)
    keys = [k for k in args.k.split(",") if k] or [""]
    mutations = [m for m in MUTATIONS if any(k in m.id for k in keys)]
    check_texts(MUTATIONS)
    if args.list:
        for m in mutations:
            print(f"{m.id:28s} {m.file}: {m.why}")
        return 0
    OUT.mkdir(exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="contband-mutation-") as tmp:
        copy = Path(tmp) / "repo"
        make_copy(copy)
        env = environment(copy)
        check_isolation(copy, env)
        for m in mutations:
            original = apply(copy, m)
            try:
                caught, dt, note = run_tests(copy, env, list(m.tests), args.timeout)
                if caught is None and args.suite:
                    caught, dt2, note = run_tests(copy, env, ["tests"], 3 * args.timeout)
                    dt += dt2
                    note = note or ("whole default suite" if caught else "")
            finally:
                (copy / m.file).write_text(original)
            rows.append((m, caught, dt, note))
            state = ("caught by " + caught if caught
                     else "survives (harmless)" if m.harmless else "SURVIVED")
            print(f"{m.id:28s} {state} ({dt:.0f} s)", flush=True)
        # a test that fails without any mutation catches nothing: check each catcher
        unmutated: dict[str, str | None] = {}
        for i, (m, caught, dt, _note) in enumerate(rows):
            if caught is None or "::" not in caught:
                continue
            if caught not in unmutated:
                unmutated[caught] = run_tests(copy, env, [caught], args.timeout)[0]
            if unmutated[caught] is not None:
                rows[i] = (m, None, dt, f"INVALID: {caught} fails without the mutation")
    survivors = [m for m, c, _, _ in rows if c is None and not m.harmless]
    print("\n" + table(rows) + summary(rows))
    every = merged(rows)
    (OUT / "results.md").write_text(table(every) + "\n" + summary(every) + "\n")
    return 1 if survivors else 0


def summary(rows) -> str:
    ran = [r for r in rows if r[1] != NOT_RUN]
    survivors = [m.id for m, c, _, _ in ran if c is None and not m.harmless]
    harmless = [m.id for m, c, _, _ in ran if c is None and m.harmless]
    out = f"\n{len(ran) - len(survivors) - len(harmless)} of {len(ran)} mutations caught"
    out += f"; harmless: {', '.join(harmless)}" if harmless else ""
    out += f"; survived: {', '.join(survivors)}" if survivors else ""
    missing = len(rows) - len(ran)
    return out + (f"; {missing} not run yet" if missing else "")


if __name__ == "__main__":
    sys.exit(main())
