"""Free vibration of the band in air at a supercritical speed ([KL09] §4.3: F = 0.127 at V = 1.4).

At V = 1.4 the default FE band in air has no linear fundamental (lost to FE flutter at
V = 1.06 on 12 elements), so the branch is started at finite amplitude
(``contband.analyses.supercritical``):

* ``rotating_wave``: the first-principles estimate (the linear air mode of the string at
  the tension raised by the amplitude), for every configuration, with its range;
* ``hb``: the HB backbone started from it at A/L = 0.01 and traced in amplitude both ways
  over A/L in (0.007, 0.03): the *first* family (the rotating wave) up to the top of the
  branch, where F -> 0 (the tension reaches m v^2), and the *return* family after that
  fold; F at A/L = 0.0078 and 0.01 on each (UZ points), mid-span and span-maximum
  amplitudes, the fold;
* ``homotopy`` (full run only): the air-density homotopy from the vacuum solution at
  A/L = 0.01 (paper mesh, 12 elements, H = 8), a third route.

Convergence: harmonics, string elements, fluid mesh family and level. Results go to
``output/supercritical.json`` (machine-readable: every value with its mesh, fluid level and
H) and a table on stdout. ``python run.py [--quick]``; ``main(**SMOKE)`` for the test.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
import warnings

import numpy as np

from contband.analyses.supercritical import (
    air_density_homotopy,
    rotating_wave,
    supercritical_backbone,
)
from contband.paper.supercritical import families
from contband.systems.fluid.band import BandInAir
from contband.systems.linear import ComplexFrequencyWarning

OUT = pathlib.Path(__file__).resolve().parent / "output"
REPORT = (0.0078, 0.01)  # [KL09] Fig. 9(d) amplitudes at V = 1.4
#: configurations: (n_elements, harmonics, mesh_level, fluid_mesh)
FULL = dict(velocity=1.4, configs=[(12, 4, 1, "graded"), (12, 8, 1, "graded"),
                                   (12, 12, 1, "graded"), (12, 16, 1, "graded"),
                                   (12, 8, 1, "paper"), (12, 8, 2, "graded"),
                                   (24, 8, 1, "graded"), (24, 12, 1, "graded")],
            rotating_wave_elements=(12, 24, 48, 96), layouts=("graded", "paper"),
            homotopy=True, max_points=150)
QUICK = dict(velocity=1.4, configs=[(12, 8, 1, "graded"), (12, 12, 1, "graded"),
                                    (12, 8, 1, "paper")],
             rotating_wave_elements=(12, 24), layouts=("graded", "paper"), homotopy=False,
             max_points=120)
SMOKE = dict(velocity=1.4, configs=[(12, 4, 1, "graded")], rotating_wave_elements=(12,),
             layouts=("graded",), homotopy=False, max_points=15)


def main(velocity, configs, rotating_wave_elements, layouts, homotopy, max_points, out=OUT):
    """Run every configuration; return the results dict (also written to JSON)."""
    out.mkdir(parents=True, exist_ok=True)
    # above V = 1 the FE string has spurious grid-scale flutter pairs; the study follows
    # the physical mode and reports where it is lost: that warning only is not shown
    warnings.filterwarnings("ignore", r".* complex \(flutter\) non-imaginary eigenvalues",
                            ComplexFrequencyWarning)
    res = {"velocity": velocity, "report_amplitudes": REPORT, "rotating_wave": [], "hb": []}
    for ne in rotating_wave_elements:
        for level, layout in ((1, lay) for lay in layouts):
            band = BandInAir(velocity=velocity, n_elements=ne, mesh_level=level,
                             fluid_mesh=layout)
            row = {"n_elements": ne, "mesh_level": level, "fluid_mesh": layout}
            for a in REPORT:
                est = rotating_wave(band, a)
                row[f"F_{a:.4f}"] = est["F"]
                row[f"tension_{a:.4f}"] = est["tension"]
            row["amplitude_min"], row["amplitude_max"] = est["amplitude_min"], \
                est["amplitude_max"]
            res["rotating_wave"].append(row)
            print(f"rotating wave  n_el={ne:3d} {layout:6s} L{level}: F(0.0078) = "
                  f"{row['F_0.0078']:.4f}, F(0.01) = {row['F_0.0100']:.4f}, range A/L "
                  f"{row['amplitude_min']:.4f}..{row['amplitude_max']:.4f}", flush=True)
    for ne, h, level, layout in configs:
        band = BandInAir(velocity=velocity, n_elements=ne, mesh_level=level, fluid_mesh=layout)
        t0 = time.perf_counter()
        bb, info = supercritical_backbone(band, (0.007, 0.03), start_amplitude=0.01,
                                          harmonics=h, max_points=max_points,
                                          report_at=REPORT)
        fam = families(bb)
        row = {"n_elements": ne, "harmonics": h, "mesh_level": level, "fluid_mesh": layout,
               "n_fluid": band.n_fluid, "estimate_F_0.0100": info["rotating_wave"]["F"],
               "points": len(bb), "ends": bb.settings["ends"],
               "seconds": time.perf_counter() - t0, **fam}
        res["hb"].append(row)
        f1 = fam["first"].get("0.0100", {}).get("F", np.nan)
        f2 = fam["return"].get("0.0100", {}).get("F", np.nan)
        g1 = fam["first"].get("0.0078", {}).get("F", np.nan)
        g2 = fam["return"].get("0.0078", {}).get("F", np.nan)
        print(f"HB n_el={ne:3d} H={h:2d} {layout:6s} L{level}: first F(0.0078, 0.01) = "
              f"{g1:.4f}, {f1:.4f}; top A/L = {fam['top']['amplitude']:.4f} (F = "
              f"{fam['top']['F']:.4f}); return F(0.01, 0.0078) = {f2:.4f}, {g2:.4f}  "
              f"[{row['seconds']:.0f} s]", flush=True)
    if homotopy:
        band = BandInAir(velocity=velocity, fluid_mesh="paper")
        t0 = time.perf_counter()
        hom = air_density_homotopy(band, 0.01, harmonics=8, max_points=400)
        last = hom.points[-1]
        res["homotopy"] = {"n_elements": 12, "harmonics": 8, "mesh_level": 1,
                           "fluid_mesh": "paper", "F": last.data["F"],
                           "amplitude": last.data["amplitude"], "points": len(hom),
                           "special": [(p.label, p.lam) for p in hom.points if p.label],
                           "seconds": time.perf_counter() - t0}
        print(f"air-density homotopy (paper mesh, 12 el, H = 8): F = {last.data['F']:.4f} "
              f"at rho = {last.lam:g}, {len(hom)} points", flush=True)
    (out / "supercritical.json").write_text(json.dumps(res, indent=1, default=float))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three configurations, no homotopy")
    args = ap.parse_args()
    main(**(QUICK if args.quick else FULL))
