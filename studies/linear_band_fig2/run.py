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

from contband.paper.domain import open_choices
from contband.paper.linear import V_FIG2, fig2_curves, supercritical_vs_elements
from contband.references import stationary_added_mass_frequency
from contband.systems.linear import ComplexFrequencyWarning

OUT = pathlib.Path(__file__).resolve().parent / "output"
V_ALL = V_FIG2
FULL = dict(level=1, velocities=V_ALL, radiation=True,
            string_elements=(12, 24, 48, 96, 192), super_velocities=(1.03, 1.05, 1.1, 1.2),
            dependence=True)
QUICK = dict(level=1, velocities=V_ALL[::3], radiation=True, string_elements=(12, 24, 48, 96),
             super_velocities=(1.03, 1.05, 1.1, 1.2), dependence=True)
SMOKE = dict(level=0, velocities=(0.0, 0.5, 1.0, 1.03, 1.2), radiation=False,
             string_elements=(12, 24), super_velocities=(1.05,), dependence=False,
             super_layouts=("graded",))


def main(level, velocities, radiation, string_elements, super_velocities, dependence,
         super_layouts=("graded", "paper"), out=OUT):
    """Compute every part; return the results dict (also written to JSON and HDF5).

    The computations are those of the reproduction's Fig. 2 section
    (:func:`contband.paper.linear.fig2_curves`, :func:`~contband.paper.linear.
    supercritical_vs_elements`, :func:`contband.paper.domain.open_choices`); this script
    writes them in its own files.
    """
    out.mkdir(parents=True, exist_ok=True)
    # above V = 1 the FE string has spurious grid-scale flutter pairs; the study follows
    # the physical mode and reports where it is lost: that warning only is not shown
    warnings.filterwarnings("ignore", r".* complex \(flutter\) non-imaginary eigenvalues",
                            ComplexFrequencyWarning)
    t0 = time.time()
    c = fig2_curves(velocities, level=level, radiation=radiation)
    v, mu = c["V"], c["mu"]
    reasons = {k: {f"{x:g}": why for x, why in r.items()} for k, r in c["reasons"].items()}
    res: dict = {"V": v.tolist(), "mesh_level": level, "fluid_mesh": "graded",
                 "n_elements": 12, "F_vacuum_exact": c["F_vacuum_exact"].tolist(),
                 "F_vacuum_fe": c["F_vacuum_fe"].tolist(), "F_air": c["F_air"].tolist(),
                 "F_air_radiation": c["F_air_radiation"].tolist(), "mu": mu,
                 "reasons": {"vacuum": reasons["vacuum FE"], "air": reasons["air"],
                             "air_radiation": reasons["air, radiation"]}}
    print(f"mu: strip {mu['strip']:.2f}, sine {mu['sine']:.2f}, FE static {mu['fe_static']:.2f}"
          f", from F(0) {mu['fe_F0']:.2f}; [KL09] F(0) ~ 1/5 implies mu ~ 24")
    print(f"{'V':>6} {'vac exact':>9} {'vac FE':>8} {'air':>8} {'air rad':>8}")
    for i, vv in enumerate(v):
        print(f"{vv:6.3f} {c['F_vacuum_exact'][i]:9.4f} {c['F_vacuum_fe'][i]:8.4f} "
              f"{c['F_air'][i]:8.4f} {c['F_air_radiation'][i]:8.4f}")
    for key, why in reasons.items():
        for vv, msg in list(why.items())[:3]:
            print(f"  {key} at V = {vv}: {msg}")
    # the supercritical fundamental in air against the string mesh (incompressible air)
    sup = []
    for row in supercritical_vs_elements(string_elements, super_velocities, level=level,
                                         layouts=super_layouts):
        flat = {"n_elements": row["n_elements"], "fluid_mesh": row["fluid_mesh"]}
        for vv in super_velocities:
            flat[f"{vv:g}"] = row["F"][vv]
            if vv in row["reason"]:
                flat[f"reason_{vv:g}"] = row["reason"][vv]
        sup.append(flat)
        print(f"air ({row['fluid_mesh']} L{level}), {row['n_elements']:3d} string elements: "
              + ", ".join(f"F({vv:g}) = " + (f"{row['F'][vv]:.4f}" if row["F"][vv] else "lost")
                          for vv in super_velocities), flush=True)
    res["supercritical_vs_elements"] = sup
    rows = open_choices(level) if dependence else []
    for r in rows:
        print(f"{r['parameter']:>12} {r['value']!s:>6}: F(V=0) = {r['F0']:.5f}, "
              f"zeta = {r['zeta_epmc']:.2e}")
    res["dependence"] = rows
    with h5py.File(out / "fig2.h5", "w") as h:
        h["V"] = v
        h["F_vacuum_exact"] = c["F_vacuum_exact"]
        h["F_vacuum_fe12"] = c["F_vacuum_fe"]
        h["F_air"] = c["F_air"]
        h["F_air_radiation_all"] = c["F_air_radiation"]
        for k, val in mu.items():  # the stationary-added-mass formula with each mu
            h[f"F_stationary_mu_{k}"] = stationary_added_mass_frequency(1, v, val)
        h.attrs["mu"] = json.dumps(mu)
        h.attrs["mesh_level"] = level
        h.attrs["parameters"] = json.dumps(dict(c["band"].p), default=str)
    (out / "fig2.json").write_text(json.dumps(res, indent=1, default=float))
    print(f"done in {time.time() - t0:.0f} s; wrote {out / 'fig2.h5'}")
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every third speed, fewer meshes")
    args = ap.parse_args()
    main(**(QUICK if args.quick else FULL))
