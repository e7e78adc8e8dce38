"""Figs. 6-9 from ``output/surface_<label>.h5`` (written by run.py); reads only the archive.

Draws, with the figure code of :mod:`contband.paper.surfaces` (the same as ``contband
reproduce``): ``fig6_backbones.png`` (backbones, Fig. 9 points marked),
``fig7_fixed_frequency.png`` (A/L against V at fixed F: level sets, direct continuations
dashed), ``fig8_fixed_amplitude.png`` (F against V at fixed A/L; air thick, vacuum thin),
``fig9_<label>.png`` (deflection snapshots over one period) and ``fig9map_<label>.png``
(x-t maps), ``surface_contours.png`` (contours of F over V, A/L); prints the comparison
and Fig. 9 tables recomputed from the archive.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

import contband as cb
from contband.paper import surfaces
from contband.plotting import save_figure

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"


def main(label="vacuum", reference=None, out=OUT):
    """Draw every figure of surface ``label`` (``reference``: thin-line surface of Fig. 8)."""
    out = pathlib.Path(out)
    tables = cb.load(out / f"surface_{label}.h5")
    results = {lab: surfaces.from_archive(tables, lab) for lab in (label, reference) if lab}
    written = []

    def save(axes, name):
        fig = getattr(axes, "figure", None) or np.asarray(axes).flat[0].figure
        written.append(save_figure(fig, out / name))
        return name

    surfaces.draw(results, save)
    print(surfaces.comparison_table(results), surfaces.fig9_table(results), sep="\n\n")
    for w in written:
        print(f"wrote {w}")
    return written


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
