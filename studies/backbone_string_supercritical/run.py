"""Vacuum string at V = 1.4, A/L = 0.01 ([KL09]: F = 0.51): what is the converged answer?

Three computations of the mode-1 free vibration at V = 1.4:

* ``fe``: the HB backbone of the u-w FE string from its linear limit (``contband.backbone``),
  for 12 ... 96 elements and several H: F at A/L = 0.0025, 0.005, 0.0078, 0.01 and the
  first branch point / fold met on the way (internal resonances of the commensurate
  spectrum F_n = n|1 - V^2|, detuned only by the discretization);
* ``kc``: the same with the independent Kirchhoff-Carrier sine-Galerkin string
  (``KirchhoffString``, N sine modes);
* ``rotating_wave``: the first-principles estimate (the linear mode of the string at the
  tension raised by the amplitude, ``contband.analyses.supercritical.rotating_wave``),
  which needs no continuation through the resonances, for 12 ... 192 elements.

Writes ``output/string_supercritical.json`` (every value with its discretization and H) and
prints the tables. ``python run.py [--quick]``; ``main(**SMOKE)`` for the test.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
import warnings

import numpy as np

import contband as cb
from contband.analyses.supercritical import rotating_wave
from contband.systems.linear import ComplexFrequencyWarning
from contband.systems.string.kirchhoff import KirchhoffString

OUT = pathlib.Path(__file__).resolve().parent / "output"
AMPS = (0.0025, 0.005, 0.0078, 0.01)
FULL = dict(velocity=1.4, fe=[(12, 4), (12, 8), (12, 12), (24, 8), (24, 12), (48, 8),
                              (48, 12), (96, 8)],
            kc=[(7, 4), (7, 8), (11, 8), (15, 8), (21, 8)],
            rotating_wave_elements=(12, 24, 48, 96, 192), max_points=300)
QUICK = dict(velocity=1.4, fe=[(12, 8), (24, 8), (48, 8)], kc=[(7, 8), (15, 8)],
             rotating_wave_elements=(12, 24, 48, 96), max_points=200)
SMOKE = dict(velocity=1.4, fe=[(12, 6)], kc=[(7, 4)], rotating_wave_elements=(12, 24),
             max_points=80)


def _trace(system, h, max_points):
    br = cb.backbone(system, (0.0, 0.0101), harmonics=h, report_at=AMPS,
                     max_points=max_points)
    uz, first = {}, None
    for p in br.points:
        if p.label == "UZ":
            uz.setdefault(f"{p.data['amplitude']:.4f}", p.data["F"])
        if p.label in ("BP", "LP") and first is None:
            first = {"label": p.label, "amplitude": p.data["amplitude"], "F": p.data["F"]}
    return {"F": uz, "first_singular": first, "status": br.status.name, "points": len(br),
            "F0": br.points[0].data["F"]}


def main(velocity, fe, kc, rotating_wave_elements, max_points, out=OUT):
    """Run all three computations; return the results dict (also written to JSON)."""
    out.mkdir(parents=True, exist_ok=True)
    # above V = 1 the FE string has spurious grid-scale flutter pairs; the study follows
    # the physical mode and reports where it is lost: that warning only is not shown
    warnings.filterwarnings("ignore", r".* complex \(flutter\) non-imaginary eigenvalues",
                            ComplexFrequencyWarning)
    res = {"velocity": velocity, "amplitudes": AMPS, "fe": [], "kc": [], "rotating_wave": []}
    for ne in rotating_wave_elements:
        s = cb.VacuumString(velocity=velocity, n_elements=ne)
        row = {"n_elements": ne, **{f"{a:.4f}": rotating_wave(s, a)["F"] for a in AMPS}}
        res["rotating_wave"].append(row)
        print(f"rotating wave {ne:4d} el.: " + ", ".join(f"F({a}) = {row[f'{a:.4f}']:.4f}"
                                                        for a in AMPS), flush=True)
    for kind, cases in (("fe", fe), ("kc", kc)):
        for n, h in cases:
            t0 = time.perf_counter()
            s = (cb.VacuumString(velocity=velocity, n_elements=n) if kind == "fe" else
                 KirchhoffString(velocity=velocity, n_modes=n))
            row = {"n": n, "harmonics": h, **_trace(s, h, max_points),
                   "seconds": time.perf_counter() - t0}
            res[kind].append(row)
            fs = ", ".join(f"{a}: {row['F'].get(f'{a:.4f}', np.nan):.4f}" for a in AMPS)
            sing = row["first_singular"]
            where = (f"{sing['label']} at A/L = {sing['amplitude']:.5f} (F = {sing['F']:.4f})"
                     if sing else "none")
            print(f"{kind} n = {n:3d}, H = {h:2d}: F0 = {row['F0']:.4f}; {fs}; first "
                  f"BP/LP: {where}  [{row['seconds']:.0f} s]", flush=True)
    (out / "string_supercritical.json").write_text(json.dumps(res, indent=1, default=float))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer meshes and H")
    args = ap.parse_args()
    main(**(QUICK if args.quick else FULL))
