"""[KL09] §4.3, Figs. 6-9 for the string in vacuum: the amplitude-frequency-velocity surface.

A thin wrapper around :mod:`contband.paper.surfaces` (the ``surfaces`` section of
``contband reproduce``, which holds the computation): the vacuum string's part of it, at
the resolution ``mode`` (``quick``, ``default`` or ``full``, see
``contband.paper.surfaces.plans``), written to ``output/surface_vacuum.h5``:

* the surface: one backbone A/L(F) per velocity of the grid (Fig. 6), with the Fig. 7
  frequencies and the Fig. 8/9 amplitudes located exactly on every backbone;
* Figs. 7 and 8 directly: free vibration at fixed frequency and at fixed amplitude (held
  exactly) continued in V, compared with the surface's level sets;
* the Fig. 9 mode shapes: spatial phase span, mid-span and span-maximum amplitude.

Run ``python studies/surface_string_vacuum/run.py [--quick | --default]``, then
``plot.py`` (which reads only the archive). ``main(**QUICK)`` / ``main(**FULL)`` return
the results; ``studies/surface_band_air/run.py`` calls the same ``main`` for the band in
air (with the vacuum surface as Fig. 8's thin lines).
"""

from __future__ import annotations

import argparse
import pathlib

import contband as cb
from contband.paper import surfaces
from contband.paper.context import Context

OUT = pathlib.Path(__file__).resolve().parent / "output"

QUICK = dict(mode="quick")
DEFAULT = dict(mode="default")
FULL = dict(mode="full")


def main(mode="full", labels=("vacuum",), out=OUT, verbose=True, execution=None):
    """Compute the surfaces of ``labels`` (the first is the study's), write the archive.

    ``execution``: keyword arguments of ``contband.execution.run_tasks`` (e.g.
    ``{"workers": 2}``) for the backbones and the direct continuations. Returns a dict:
    ``results`` (one ``ModelResult`` per label), and of the first label ``surface``,
    ``directs``, ``fig7`` / ``fig8`` (comparison rows), ``fig9`` (rows), ``refusals``,
    ``suspect``, ``notes`` (direct continuations without a branch), plus ``reference``
    (the vacuum result next to the air one), ``archive``.
    """
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = surfaces.plans(mode)
    ctx = Context(mode=mode, out=out, execution=dict(execution or {}))  # no archive writer
    results = {lab: surfaces.compute(todo[lab], runner=ctx.runner(f"surface_{lab}"),
                                     execution=ctx.execution, log=print if verbose else None)
               for lab in labels}
    branches = []
    for r in results.values():
        branches += r.surface.archive_branches() + r.directs
    path = out / f"surface_{labels[0]}.h5"
    cb.write(path, branches)
    if verbose:
        print(surfaces.backbone_table(results), surfaces.comparison_table(results),
              surfaces.fig9_table(results), sep="\n\n")
        values, _ = surfaces.values(results) if len(results) == 2 else ({}, [])
        for key, v in values.items():
            print(f"{key}: {v.shown()} -- {v.note}")
        print(f"wrote {path}")
    first = results[labels[0]]
    return dict(results=results, surface=first.surface, directs=first.directs,
                fig7=first.fig7, fig8=first.fig8, fig9=first.fig9,
                refusals=first.surface.refusals, suspect=first.suspect,
                notes=[f"{b.name}: {b.settings['refusal']}" for b in first.directs
                       if not len(b)],
                reference=results.get("vacuum") if labels[0] != "vacuum" else None,
                archive=path, seconds=first.seconds)


def parse(description: str) -> dict:
    """``--quick`` / ``--default`` (else full) and ``--workers N``."""
    p = argparse.ArgumentParser(description=description)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="coarse and short (smoke test)")
    g.add_argument("--default", action="store_true", help="the default of contband reproduce")
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    a = p.parse_args()
    mode = "quick" if a.quick else "default" if a.default else "full"
    return dict(mode=mode, execution={"workers": a.workers} if a.workers > 1 else None)


if __name__ == "__main__":
    main(**parse(__doc__.splitlines()[0]))
