"""[KL09] §4.3, Figs. 6-9 for the band in air (``BandInAir``, decomposed, rigid walls).

The same computation as ``studies/surface_string_vacuum/run.py`` (whose ``main`` it calls)
for the band in air, plus the vacuum surface of the same string as the thin lines of
Fig. 8; writes ``output/surface_air.h5``. Supercritical speeds depend on the backbone
starting from the fundamental coupled mode: a speed where ``backbone`` refuses is
reported as "no branch", and a backbone that starts above F = 5 (a spurious root, see
issue 8) is reported as suspect and left out of the figures.

Run ``python studies/surface_band_air/run.py [--quick]`` then ``plot.py``.
"""

from __future__ import annotations

import argparse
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
FULL = dict(model="band", label="air", velocities=VAC.GRID, amplitude_max=0.01,
            harmonics="auto", n_elements=12, mesh_level=1,
            fig7=((0.1, (0.0, 0.99)), (0.2, (0.0, 0.99)), (0.25, (0.0, 0.99)),
                  (0.3, (0.0, 0.99)), (0.15, (1.01, 1.5))),
            fig8=(0.0025, 0.005, 0.0078, 0.01), fig8_range=(0.0, 1.5),
            reference=dict(model="string", n_elements=12, label="vacuum",
                           velocities=VAC.GRID, harmonics="auto"))
QUICK = dict(model="band", label="air", velocities=(0.0, 0.6, 0.65, 0.99, 1.4),
             amplitude_max=0.01, harmonics=4, n_elements=6, mesh_level=0,
             fig7=((0.23, (0.5, 0.8)),), fig8=(0.005,), fig8_range=(0.6, 0.99),
             reference=dict(model="string", n_elements=6, label="vacuum",
                            velocities=(0.0, 0.6, 0.99, 1.4), harmonics=4))


def main(out=OUT, **params):
    """Run the air study (see ``surface_string_vacuum/run.py: main``); returns its results."""
    return VAC.main(out=out, **params)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="coarse mesh, few speeds (smoke test)")
    main(**(QUICK if p.parse_args().quick else FULL))
