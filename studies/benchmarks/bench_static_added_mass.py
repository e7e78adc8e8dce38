"""The incompressible F(V = 0) of the band in air: time per evaluation, old and new solve.

One evaluation is what ``contband reproduce --full`` does some 60 times on fine fluid
meshes (domain, convergence and loading sections): build the mesh, assemble, the static
added mass :math:`\\rho_f S^TH^+S` (:func:`contband.systems.fluid.static_added_mass`),
one small eigenproblem (:func:`contband.paper._common.f0_incompressible`). The ``old``
solve is kept here as it was (one node grounded, SuperLU on the whole matrix in its
default COLAMD order with partial pivoting); ``new`` is the library's (the load's
symmetry class, nested dissection, no pivoting). Per case, interleaved repeats, one BLAS
thread, medians:

* ``build``: mesh and matrices (``fluid_domain``, shared by both);
* ``old`` / ``new``: the added mass from the matrices; ``new/old`` their ratio;
* the whole evaluation before and after (``build`` + solve + eigenproblem);
* ``dF/F``: the relative difference of F(V = 0) between the two solves, and the LU nonzeros.

``--orders``: the fill-reducing orders on the new solve's matrix (the loaded symmetry class
of graded level 3, half model, z_extent 0.0948): LU nonzeros and factorization times of
nested dissection (:mod:`contband.systems.fluid.ordering`) against SuperLU's
``MMD_AT_PLUS_A`` and ``COLAMD``.

Run from the repository root (about 10 minutes at load 3; ``--quick``: levels 1-2 only)::

    nice -n 10 python studies/benchmarks/bench_static_added_mass.py [--repeats 3] [--orders]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from contband.paper._common import f0_of_added_mass
from contband.systems.fluid import static_added_mass
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.domain import fluid_domain

#: (label, BandInAir parameters): what the reproduction evaluates (fluid_level, f0_domain).
CASES = (
    ("graded L1 doubled, half", dict(mesh_level=1, half_model="yes")),
    ("graded L2 doubled, half", dict(mesh_level=2, half_model="yes")),
    ("graded L2 single, half, y_margin 0.5", dict(mesh_level=2, half_model="yes",
                                                  slit_edges="single")),
    ("graded L3 doubled, half", dict(mesh_level=3, half_model="yes")),
    ("graded L3 single, half, z_extent 0.0948", dict(mesh_level=3, half_model="yes",
                                                     slit_edges="single", z_extent=0.0948)),
    ("paper L3 (full model)", dict(mesh_level=3, fluid_mesh="paper")),
)


def old_static_added_mass(matrices, density):
    """The solve before this benchmark's change (rigid walls): kept for the comparison."""
    n = matrices.n_fluid
    free = np.arange(1, n)  # node 0 grounded
    h = matrices.H[free][:, free].tocsc()
    rhs = matrices.S[free].toarray()
    lu = spla.splu(h)
    ma = density * (rhs.T @ lu.solve(rhs))
    return 0.5 * (ma + ma.T), lu.L.nnz + lu.U.nnz


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def case(kw: dict, repeats: int) -> dict:
    band = BandInAir(**kw)
    key = band._key
    mesh, fl = band.mesh, band.fluid
    sym = mesh.symmetry_factor
    w = np.asarray(band.string.w_dofs)[fl.string_nodes - 1]
    t_build, t_old, t_new, t_eig = [], [], [], []
    for _ in range(repeats):
        fluid_domain.cache_clear()
        _, t = _timed(lambda: fluid_domain(*key))
        t_build.append(t)
        (ma_old, nnz_old), t = _timed(lambda: old_static_added_mass(fl, 1.2))
        t_old.append(t)
        ma_new, t = _timed(lambda: static_added_mass(fl, mesh, 1.2))
        t_new.append(t)
        f_new, t = _timed(lambda: _f0(band, w, sym * ma_new))
        t_eig.append(t)
    f_old = _f0(band, w, sym * ma_old)
    med = {k: statistics.median(v) for k, v in
           (("build", t_build), ("old", t_old), ("new", t_new), ("eig", t_eig))}
    return dict(n_fluid=band.n_fluid, **med, f_old=f_old, f_new=f_new,
                d_ma=float(abs(ma_new - ma_old).max() / abs(ma_old).max()),
                nnz_old=nnz_old)


def _f0(band, w_cols, ma):
    s = band.string
    full = np.zeros((s.n_dof, s.n_dof))
    full[np.ix_(w_cols, w_cols)] = ma
    w = np.asarray(s.w_dofs)
    return f0_of_added_mass(full[np.ix_(w, w)], s)


def orders(repeats: int) -> None:
    """LU fill and factorization time of three orders of the class system (graded L3)."""
    from contband.systems.fluid.acoustic import _static_system
    from contband.systems.fluid.ordering import nested_dissection

    band = BandInAir(mesh_level=3, half_model="yes", slit_edges="single", z_extent=0.0948)
    h, _, ijk = _static_system(band.mesh, band.fluid.H, band.fluid.S,
                               np.zeros(band.n_fluid, dtype=bool))
    o = nested_dissection(ijk)
    sym = dict(diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    variants = {
        "nested dissection": lambda: spla.splu(h[o][:, o].tocsc(), permc_spec="NATURAL", **sym),
        "MMD_AT_PLUS_A": lambda: spla.splu(h.tocsc(), permc_spec="MMD_AT_PLUS_A", **sym),
        "COLAMD (pivoting)": lambda: spla.splu(h.tocsc()),
    }
    times = {k: [] for k in variants}
    fill = {}
    for _ in range(repeats):
        for k, fn in variants.items():
            lu, t = _timed(fn)
            times[k].append(t)
            fill[k] = lu.L.nnz + lu.U.nnz
    base = statistics.median(times["nested dissection"])
    print(f"class system of graded L3 (half, z_extent 0.0948): {h.shape[0]} unknowns")
    for k in variants:
        t = statistics.median(times[k])
        print(f"  {k:20s} LU nonzeros {fill[k] / 1e6:6.2f} M  factorize {t:6.2f} s "
              f"({t / base:.2f} x nested dissection)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="levels 1 and 2 only")
    ap.add_argument("--orders", action="store_true", help="also compare the LU orders")
    args = ap.parse_args()
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min); "
          f"{args.repeats} repeats, medians, one BLAS thread")
    print(f"{'case':42s} {'DOFs':>6s} {'build':>6s} {'old':>7s} {'new':>6s} {'new/old':>7s}"
          f" {'eval before':>11s} {'after':>6s} {'ratio':>6s} {'dF/F':>8s} {'dMa':>8s}")
    with threadpool_limits(1):
        for label, kw in CASES:
            if args.quick and kw["mesh_level"] > 2:
                continue
            r = case(kw, args.repeats)
            before = r["build"] + r["old"] + r["eig"]
            after = r["build"] + r["new"] + r["eig"]
            print(f"{label:42s} {r['n_fluid']:6d} {r['build']:6.2f} {r['old']:7.2f} "
                  f"{r['new']:6.2f} {r['new'] / r['old']:7.3f} {before:11.2f} {after:6.2f} "
                  f"{after / before:6.3f} {abs(r['f_new'] / r['f_old'] - 1):8.1e} "
                  f"{r['d_ma']:8.1e}", flush=True)
        if args.orders:
            orders(args.repeats)
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
