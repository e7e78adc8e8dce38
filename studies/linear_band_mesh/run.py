"""Fluid mesh convergence of the band in air, F(V = 0), and the domain study (issue 8 item 5).

F(V = 0) = omega_1/omega_l0 of the band (12 string elements) with the incompressible
added mass rho S^T H^+ S (quasi-static air: compressibility changes F by 3e-4 at level 1),
rigid walls, for

* the two mesh families of ``BandInAir`` (``fluid_mesh = paper | graded``, levels 0-3) with
  doubled or single slit-edge nodes;
* a uniform-in-y refinement family with single edges (the exact slit geometry, whose
  Galerkin added mass is a rigorous lower bound, so F is an upper bound), half model,
  r = 1 ... 4, extrapolated with the observed rate: the converged reference;
* the domain (y margin, z extent, x margin) on the graded level-2 mesh with single and
  doubled edges: which trends are confinement physics and which are mesh artefacts, and
  which domain would give the paper's F ~ 1/5.

Writes ``output/mesh.json`` and prints the tables. ``python run.py [--quick]``;
``main(**SMOKE)`` for the test.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

from contband.paper._common import f0_incompressible, f0_of_added_mass
from contband.paper.convergence import extrapolate
from contband.paper.domain import TARGET, paper_root
from contband.systems.fluid.acoustic import assemble, static_added_mass
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.mesh import BoxMesh, graded_coordinates
from contband.systems.string.vacuum import VacuumString

OUT = pathlib.Path(__file__).resolve().parent / "output"
DOMAIN = (("y_margin", (0.1, 0.25, 0.5, 1.0, 2.0)), ("z_extent", (0.1, 0.3, 0.5, 1.0, 2.0)),
          ("x_margin", (0.0, 0.25, 0.5, 1.0)))
FULL = dict(levels=(0, 1, 2, 3), family=(1, 2, 3, 4), domain_level=2, domain=DOMAIN,
            find_fifth=True)
QUICK = dict(levels=(0, 1, 2), family=(1, 2, 3), domain_level=1, domain=DOMAIN,
             find_fifth=True)
SMOKE = dict(levels=(0, 1), family=(1,), domain_level=1, domain=(("y_margin", (0.25, 1.0)),),
             find_fifth=False)


def f0_band(**kw) -> tuple[float, int]:
    """Incompressible F(V = 0) of ``BandInAir(**kw)`` and its fluid DOF count."""
    band = BandInAir(**kw)
    return f0_incompressible(band), band.n_fluid


def family_mesh(r: int) -> BoxMesh:
    """Single-edge refinement family (half model): 2r elements across the half band,
    edge-graded 4:1, margins whose first element matches the band's edge element."""
    nyb, gb = 2 * r, 4.0
    a = (gb - 1) / (gb + 1)
    t = np.linspace(0.5, 1, nyb + 1)
    y = 0.47 * (t - a * np.sin(2 * np.pi * t) / (2 * np.pi) - 0.5)
    edge = y[-1] - y[-2]
    nym = 1
    while graded_coordinates(0.5, nym, max(1.3 ** (nym - 1), 1.0))[1] > 1.05 * edge:
        nym += 1
    return BoxMesh(nx_band=12 * r, nx_margin=3 * r, ny_band=nyb, ny_margin=nym, nz=7 * r,
                   grading=3.0, band_grading=gb, slit_y_edges=False, symmetric_half=True)


def f0_mesh(mesh: BoxMesh) -> float:
    """Incompressible F(V = 0) for a BoxMesh (12 string elements)."""
    s = VacuumString()
    fl = assemble(mesh, 343.0, ())
    ma = static_added_mass(fl, mesh, 1.2) * mesh.symmetry_factor
    out = np.zeros((s.n_dof // 2, s.n_dof // 2))
    out[np.ix_(fl.string_nodes - 1, fl.string_nodes - 1)] = ma
    return f0_of_added_mass(out, s)


def main(levels, family, domain_level, domain, find_fifth, out=OUT):
    """Compute every table; return the results dict (also written to JSON)."""
    out.mkdir(parents=True, exist_ok=True)
    res: dict = {"levels": [], "family": [], "domain": []}
    print(f"{'mesh':>8} {'edges':>8} {'level':>5} {'n_fluid':>8} {'F(V=0)':>9}")
    for layout in ("paper", "graded"):
        for edges in ("doubled", "single"):
            for lv in levels:
                if lv == 0 and layout == "graded":
                    continue  # level 0 is the same coarse test mesh for both
                t0 = time.perf_counter()
                f, n = f0_band(mesh_level=lv, fluid_mesh=layout, slit_edges=edges)
                res["levels"].append({"fluid_mesh": layout, "slit_edges": edges, "level": lv,
                                      "n_fluid": n, "F0": f,
                                      "seconds": time.perf_counter() - t0})
                print(f"{layout:>8} {edges:>8} {lv:5d} {n:8d} {f:9.5f}", flush=True)
    gs = [r["F0"] for r in res["levels"] if r["fluid_mesh"] == "graded"
          and r["slit_edges"] == "single" and r["level"] >= 1]
    if len(gs) >= 3:  # graded single-edge levels 1, 2, 3: h = 1, 1/2, 1/3
        res["graded_single_extrapolated"], res["graded_single_rate"] = extrapolate(
            1.0 / np.arange(1, len(gs) + 1), np.array(gs))
        print(f"graded single-edge levels extrapolated: F(V = 0) = "
              f"{res['graded_single_extrapolated']:.5f} (rate {res['graded_single_rate']:.2f})")
    hs, fs = [], []
    for r in family:
        t0 = time.perf_counter()
        mesh = family_mesh(r)
        f = f0_mesh(mesh)
        hs.append(1.0 / r)
        fs.append(f)
        res["family"].append({"r": r, "n_fluid_half": mesh.n_nodes, "F0": f,
                              "seconds": time.perf_counter() - t0})
        print(f"single-edge family r = {r}: {mesh.n_nodes} DOFs (half model), F = {f:.5f}",
              flush=True)
    if len(fs) >= 3:
        res["converged_F0"], res["observed_rate"] = extrapolate(np.array(hs), np.array(fs))
        print(f"extrapolated F(V = 0) = {res['converged_F0']:.5f} (rate p = "
              f"{res['observed_rate']:.2f}); upper bound {min(fs):.5f}")
    base = dict(mesh_level=domain_level, half_model="yes")
    for name, values in domain:
        for edges in ("single", "doubled"):
            row = {"parameter": name, "slit_edges": edges, "values": values,
                   "F0": [f0_band(**base, slit_edges=edges, **{name: v})[0] for v in values]}
            res["domain"].append(row)
            print(f"{name:>8} {edges:>8}: " + ", ".join(f"{v}: {f:.4f}" for v, f in
                                                       zip(values, row["F0"])), flush=True)
    if find_fifth:  # confinement that gives [KL09]'s F(0) = 0.221 with the exact slit
        z5 = paper_root("z_extent", level=domain_level)[0]  # single edges, half model
        res["z_extent_for_paper_F0"] = z5
        paper = [f0_band(mesh_level=1, fluid_mesh="paper", y_margin=y)[0] for y in (1, 2, 3)]
        res["paper_layout_y_margin_1_2_3"] = paper
        print(f"exact slit: F = {TARGET:g} needs walls at z = +-{z5:.3f} m; the paper layout "
              f"(doubled edges, one element across) gives F = {paper[0]:.4f}, {paper[1]:.4f}, "
              f"{paper[2]:.4f} with y margins of 1, 2, 3 m (a wider effective slit)")
    (out / "mesh.json").write_text(json.dumps(res, indent=1, default=float))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="levels <= 2, family r <= 3")
    args = ap.parse_args()
    main(**(QUICK if args.quick else FULL))
