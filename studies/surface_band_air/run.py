"""[KL09] §4.3, Figs. 6-9 for the band in air (``BandInAir``, decomposed, rigid walls).

The same computation as ``studies/surface_string_vacuum/run.py`` (whose ``main`` it
calls; both are thin wrappers around :mod:`contband.paper.surfaces`) for the band in
air, plus the vacuum surface of the same string as the thin lines of Fig. 8; writes
``output/surface_air.h5``. A speed where the backbone refuses (no linear fundamental:
above V = 1.05 on 12 elements) is reported as "no branch" with the reason; at V = 1.4
the Fig. 9 points come from the backbone started from the rotating wave.

Run ``python studies/surface_band_air/run.py [--quick | --default] [--workers N]`` then
``plot.py``.
"""

from __future__ import annotations

import importlib.util
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"


def _vacuum_study():
    path = HERE.parent / "surface_string_vacuum" / "run.py"
    spec = importlib.util.spec_from_file_location("surface_string_vacuum_run", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


VAC = _vacuum_study()
QUICK = dict(mode="quick")
DEFAULT = dict(mode="default")
FULL = dict(mode="full")


def main(out=OUT, **params):
    """Run the air study (see ``surface_string_vacuum/run.py: main``); returns its results."""
    return VAC.main(labels=("air", "vacuum"), out=out, **params)


if __name__ == "__main__":
    main(**VAC.parse(__doc__.splitlines()[0]))
