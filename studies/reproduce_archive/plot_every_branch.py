"""Reopen a ``contband reproduce`` archive: draw every branch ``contband info`` lists.

For an archive written by ``contband reproduce`` (``--quick`` or default), this runs
``contband info FILE``, takes every name of its "plottable" listing and runs
``contband plot FILE --branch NAME --out DIR/NAME.png`` on each, through the command
line's own entry point. It prints one line per name (exit code, PNG size, seconds) and a
summary, and exits 1 if any name fails or draws an empty picture.

Usage::

    contband reproduce --quick --out rq
    python studies/reproduce_archive/plot_every_branch.py rq/reproduce.h5 --out rq/plots
"""

from __future__ import annotations

import argparse
import contextlib
import io
import pathlib
import re
import sys
import time

from contband.cli import main as cli


def listed(path: pathlib.Path) -> list[str]:
    """The names of the "plottable" listing of ``contband info PATH``."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli(["info", str(path)])
    if code != 0:
        raise SystemExit(f"contband info {path} exited with {code}")
    text = buf.getvalue()
    if "plottable (contband plot" not in text:
        return []
    block = text.split("plottable (contband plot", 1)[1].splitlines()[1:]
    return [ln.strip().split(": ", 1)[0] for ln in block if ln.startswith("    ")]


def plot_all(path: pathlib.Path, out: pathlib.Path, log=print) -> dict[str, tuple]:
    """Plot every listed name; ``{name: (exit code, PNG bytes, seconds)}``."""
    out.mkdir(parents=True, exist_ok=True)
    done = {}
    for name in listed(path):
        png = out / (re.sub(r"[^A-Za-z0-9_.-]+", "_", name) + ".png")
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            code = cli(["plot", str(path), "--branch", name, "--out", str(png)])
        size = png.stat().st_size if png.exists() else 0
        done[name] = (code, size, time.perf_counter() - t0)
        log(f"{name}: exit {code}, {size} bytes, {done[name][2]:.1f} s")
    return done


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("archive", type=pathlib.Path)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("plots"))
    args = p.parse_args(argv)
    done = plot_all(args.archive, args.out)
    bad = [n for n, (code, size, _) in done.items() if code != 0 or size < 10_000]
    print(f"{len(done)} plottable names, {len(done) - len(bad)} drawn"
          + (f"; failed: {', '.join(bad)}" if bad else ""))
    return 1 if bad or not done else 0


if __name__ == "__main__":
    sys.exit(main())
