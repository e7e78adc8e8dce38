"""Figs. 6-9 of the band in air from ``output/surface_air.h5`` (vacuum as Fig. 8's thin lines).

Reads only the archive written by run.py; the figures are those of
``studies/surface_string_vacuum/plot.py`` (whose ``main`` it calls), drawn by
:func:`contband.paper.surfaces.draw`.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"


def _vacuum_plot():
    path = HERE.parent / "surface_string_vacuum" / "plot.py"
    spec = importlib.util.spec_from_file_location("surface_string_vacuum_plot", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(out=OUT):
    """Draw the air figures; returns the written paths."""
    return _vacuum_plot().main(label="air", reference="vacuum", out=out)


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
