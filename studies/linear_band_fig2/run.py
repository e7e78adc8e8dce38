"""[KL09] Fig. 2: fundamental F = omega/omega_l0 against V, in vacuum and in air.

Every frequency is that of the physically identified mode 1 (``linear_frequency``: the
critical speed V = 1 is refused, supercritical modes are followed in V from V = 1+, a
grid-scale FE mode is refused). Where the mode has no real frequency the table says why
(``reason``), instead of printing a spurious root. Parts:

* F(V) for V in 0 ... 1.5: vacuum exact |1 - V^2| and FE (12 elements); in air with rigid
  walls and with radiation on all faces (default graded fluid mesh, level 1); the
  stationary-added-mass formula F = (1 - V^2)/sqrt(1 + mu (1 - V^2)) with the strip,
  sine and FE values of mu;
* the supercritical fundamental in air against the number of string elements
  (incompressible added mass; ``string_mode``): on 12 elements it is lost to FE flutter
  at V = 1.06, with finer strings it continues with F rising steeply;
* the dependence of F(V = 0) on what [KL09] leaves open (air density, domain, radiation).

Writes ``output/fig2.h5`` and ``output/fig2.json``; ``python run.py [--quick]``;
``main(**SMOKE)`` for the test (fluid mesh convergence: ``studies/linear_band_mesh``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
import warnings

import h5py
import numpy as np

from contband._core.errors import ContbandError
from contband.analyses.linear_air import linear_frequency, modal_mass_ratio
from contband.references import moving_string_frequencies, stationary_added_mass_frequency
from contband.systems.fluid.band import BandInAir
from contband.systems.linear import string_mode
from contband.systems.string.vacuum import VacuumString

OUT = pathlib.Path(__file__).resolve().parent / "output"
V_ALL = tuple(np.round(np.concatenate([np.linspace(0, 0.95, 20),
                                       [0.97, 0.99, 1.0, 1.01, 1.02, 1.03, 1.04],
                                       np.linspace(1.05, 1.5, 10)]), 4))
FULL = dict(level=1, velocities=V_ALL, radiation=True,
            string_elements=(12, 24, 48, 96, 192), super_velocities=(1.03, 1.05, 1.1, 1.2),
            dependence=True)
QUICK = dict(level=1, velocities=V_ALL[::3], radiation=True, string_elements=(12, 24, 48, 96),
             super_velocities=(1.03, 1.05, 1.1, 1.2), dependence=True)
SMOKE = dict(level=0, velocities=(0.0, 0.5, 1.0, 1.03, 1.2), radiation=False,
             string_elements=(12, 24), super_velocities=(1.05,), dependence=False,
             super_layouts=("graded",))


def _curve(factory, velocities):
    """F(V) (NaN where no mode) and the one-line reason for every missing value."""
    f, reasons = np.full(len(velocities), np.nan), {}
    for i, v in enumerate(velocities):
        try:
            f[i] = linear_frequency(factory(float(v)))[0]
        except ContbandError as exc:
            reasons[f"{v:g}"] = str(exc)
    return f, reasons


def main(level, velocities, radiation, string_elements, super_velocities, dependence,
         super_layouts=("graded", "paper"), out=OUT):
    """Compute every part; return the results dict (also written to JSON and HDF5)."""
    out.mkdir(parents=True, exist_ok=True)
    warnings.simplefilter("ignore")
    t0 = time.time()
    v = np.asarray(velocities, dtype=float)
    res: dict = {"V": v.tolist(), "mesh_level": level, "fluid_mesh": "graded",
                 "n_elements": 12}
    f_exact = moving_string_frequencies(1, v)
    f_fe, why_fe = _curve(lambda x: VacuumString(velocity=x), v)
    f_air, why_air = _curve(lambda x: BandInAir(velocity=x, mesh_level=level), v)
    f_rad, why_rad = (_curve(lambda x: BandInAir(velocity=x, mesh_level=level,
                                                 radiation="all"), v)
                      if radiation else (np.full(v.size, np.nan), {}))
    b0 = BandInAir(mesh_level=level)
    rho, b, length, m = 1.2, b0.p["width"], b0.p["length"], b0.p["mass_per_length"]
    f0, _, phi = linear_frequency(b0)
    mu = {"strip": rho * np.pi * b**2 / 4 / m, "sine": 2 * rho * b * length / np.pi / m,
          "fe_static": modal_mass_ratio(b0, phi), "fe_F0": 1.0 / f0**2 - 1.0}
    res.update(F_vacuum_exact=f_exact.tolist(), F_vacuum_fe=f_fe.tolist(),
               F_air=f_air.tolist(), F_air_radiation=f_rad.tolist(), mu=mu,
               reasons={"vacuum": why_fe, "air": why_air, "air_radiation": why_rad})
    print(f"mu: strip {mu['strip']:.2f}, sine {mu['sine']:.2f}, FE static {mu['fe_static']:.2f}"
          f", from F(0) {mu['fe_F0']:.2f}; [KL09] F(0) ~ 1/5 implies mu ~ 24")
    print(f"{'V':>6} {'vac exact':>9} {'vac FE':>8} {'air':>8} {'air rad':>8}")
    for i, vv in enumerate(v):
        print(f"{vv:6.3f} {f_exact[i]:9.4f} {f_fe[i]:8.4f} {f_air[i]:8.4f} {f_rad[i]:8.4f}")
    for key, why in (("vacuum FE", why_fe), ("air", why_air)):
        for vv, msg in list(why.items())[:3]:
            print(f"  {key} at V = {vv}: {msg[:160]}...")
    # the supercritical fundamental in air against the string mesh (incompressible air)
    sup = []
    for layout, ne in ((lay, n) for lay in super_layouts for n in string_elements):
        band = BandInAir(mesh_level=level, n_elements=ne, fluid_mesh=layout)
        ma = band.static_added_mass()
        row = {"n_elements": ne, "fluid_mesh": layout}
        for vv in super_velocities:
            try:
                om, _ = string_mode(band.string.with_params(velocity=vv), 1, added_mass=ma)
                row[f"{vv:g}"] = om / band.omega_l0
            except ContbandError as exc:
                row[f"{vv:g}"] = None
                row[f"reason_{vv:g}"] = str(exc)
        sup.append(row)
        print(f"air ({layout} L{level}), {ne:3d} string elements: " + ", ".join(
            f"F({vv:g}) = " + (f"{row[f'{vv:g}']:.4f}" if row[f"{vv:g}"] else "lost")
            for vv in super_velocities), flush=True)
    res["supercritical_vs_elements"] = sup
    rows = []
    if dependence:  # F(V = 0) against what [KL09] leaves open
        cases = ([("air_density", x) for x in (1.0, 1.2, 1.4)]
                 + [("z_extent", x) for x in (0.5, 1.0, 2.0)]
                 + [("y_margin", x) for x in (0.25, 0.5, 1.0)]
                 + [("radiation", x) for x in ("none", "z", "all")])
        for name, x in cases:
            f, z, _ = linear_frequency(BandInAir(mesh_level=level, **{name: x}))
            rows.append({"parameter": name, "value": x, "F0": f, "zeta_epmc": z})
            print(f"{name:>12} {x!s:>6}: F(V=0) = {f:.5f}, zeta = {z:.2e}")
    res["dependence"] = rows
    with h5py.File(out / "fig2.h5", "w") as h:
        h["V"] = v
        h["F_vacuum_exact"] = f_exact
        h["F_vacuum_fe12"] = f_fe
        h["F_air"] = f_air
        h["F_air_radiation_all"] = f_rad
        for k, val in mu.items():
            h[f"F_stationary_mu_{k}"] = stationary_added_mass_frequency(1, v, val)
        h.attrs["mu"] = json.dumps(mu)
        h.attrs["mesh_level"] = level
        h.attrs["parameters"] = json.dumps(dict(b0.p), default=str)
    (out / "fig2.json").write_text(json.dumps(res, indent=1, default=float))
    print(f"done in {time.time() - t0:.0f} s; wrote {out / 'fig2.h5'}")
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every third speed, fewer meshes")
    args = ap.parse_args()
    main(**(QUICK if args.quick else FULL))
