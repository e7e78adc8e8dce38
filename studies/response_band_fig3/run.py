"""[KL09] Fig. 3: forced response A/L vs F of the band in air at V = 0.5 (curve AB).

Decomposed formulation (identical to the full model to solver precision: the fluid is
linear and condensed exactly per harmonic; checked in ``tests/test_studies_smoke.py``),
8 harmonics, radiation off (lossless closed air box), force and structural damping of
``studies/benchmarks/bench_table1.py`` (0.5 N, 0.5 N s/m^2: peak A/L ~ 0.01).

Usage: ``python studies/response_band_fig3/run.py [--level 0|1] [--formulation full]
[--smoke]``; writes ``output/fig3.h5`` (``contband.write``).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

from threadpoolctl import threadpool_limits

import contband
from contband.systems.fluid.band import BandInAir

HERE = pathlib.Path(__file__).resolve().parent
VELOCITY, FORCE, DAMPING, HARMONICS = 0.5, 0.5, 0.5, 8
F_RANGE = (0.22, 0.31)


def run(level: int = 0, formulation: str = "decomposed", radiation: str = "none",
        f_range=F_RANGE, out: pathlib.Path | None = None):
    system = BandInAir(velocity=VELOCITY, force=FORCE, damping=DAMPING, mesh_level=level,
                       formulation=formulation, radiation=radiation, fluid_mesh="paper")
    w = (f_range[0] * system.omega_l0, f_range[1] * system.omega_l0)
    t0 = time.perf_counter()
    branch = contband.forced_response(system, w, harmonics=HARMONICS, name="AB")
    branch.settings.update(study="KL09 Fig. 3", mesh_level=level, n_fluid=system.n_fluid,
                           time_s=time.perf_counter() - t0)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        contband.write(out, branch)
    return branch


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", type=int, default=0, help="fluid mesh level (1: 2872 DOFs)")
    ap.add_argument("--formulation", default="decomposed", choices=("full", "decomposed"))
    ap.add_argument("--radiation", default="none")
    ap.add_argument("--smoke", action="store_true", help="short range, level 0")
    ap.add_argument("--out", type=pathlib.Path, default=HERE / "output" / "fig3.h5")
    a = ap.parse_args(argv)
    f_range = (0.22, 0.23) if a.smoke else F_RANGE
    with threadpool_limits(1):
        br = run(0 if a.smoke else a.level, a.formulation, a.radiation, f_range, a.out)
    amp = br.column("amplitude")
    print(f"{len(br)} points, {br.message}; max A/L = {amp.max():.5f}; "
          f"LP at F = {[round(p.data['F'], 4) for _, p in br.special('LP')]}; "
          f"{br.settings['time_s']:.1f} s -> {a.out}")
    return 0 if br.success else 1


if __name__ == "__main__":
    sys.exit(main())
