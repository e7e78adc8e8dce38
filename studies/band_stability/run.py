"""Stability of the band in air: the numbers of docs/stability.md, "The band in air".

Prints (and writes ``output/band_stability.json``):

1. Hill's method on the modal state model against the monodromy matrix of its
   variational equations (time integration, independent of the HB code) at E = 1 GPa
   (the paper's band) for perturbation bases H' = 4, 8, 12, and at E = 0.1 GPa;
2. for the ``decomposed`` band, the error of the state model's exponents against the
   exact ones (Newton on the nonlinear Hill eigenproblem with the condensed operator at
   complex frequencies) for 5 ... 80 fluid modes, closed box and radiation on all faces;
3. the time of the dense companion eigenproblem, standard (mass inverted block by
   block) against QZ on the generalized pencil, at 2N = 1700.

Run from the repository root: ``python studies/band_stability/run.py [--quick]``
(``--quick``: no time integration, 5 and 20 modes, a small eigenproblem; about 8 s; run by
tests/test_studies_smoke.py). One BLAS thread.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.stability import (
    _companion_eig,
    floquet,
    hill_matrices,
    state_model,
    to_state_model,
)
from contband.systems.fluid.band import BandInAir

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).parent / "output"
COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5)


def _tests():
    """The independent references of tests/test_band_stability.py (monodromy, exact exponent)."""
    spec = importlib.util.spec_from_file_location("tbs", ROOT / "tests/test_band_stability.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def hill_vs_monodromy(t, youngs_modulus: float, bases=(4, 8, 12)) -> dict:
    """Largest multiplier error of the leading six and of all, per Hill basis."""
    band = BandInAir(formulation="modal", n_modes=10, radiation="all", force=0.5, damping=0.01,
                     youngs_modulus=youngs_modulus, **COARSE)
    omega = 0.25 * band.omega_l0
    hb = cb.HarmonicBalance(band, 4)
    x = t._solve(hb, omega)
    hb_s, x_s = to_state_model(hb, x, omega)
    start = time.perf_counter()
    mu = np.linalg.eigvals(t._monodromy(hb_s.system, hb_s.coefficients(x_s), omega))
    out = {"E": youngs_modulus, "integration_s": time.perf_counter() - start}
    for h in bases:
        fl = floquet(hb, x, omega, n_harmonics=h)
        err = t._match(fl.multipliers, mu)
        top = np.argsort(-np.abs(fl.multipliers))[:6]
        out[f"H'={h}"] = {"leading6": float(err[top].max()), "all": float(err.max())}
    return out


def mode_convergence(t, radiation: str, n_modes=(5, 10, 20, 40, 80)) -> dict:
    """max |d lambda| and max |d Re lambda| of the string-dominated exponents, and times."""
    band = BandInAir(formulation="decomposed", radiation=radiation, force=0.5, damping=0.01,
                     **COARSE)
    omega, h = 0.25 * band.omega_l0, 4
    hb = cb.HarmonicBalance(band, h)
    x = t._solve(hb, omega)
    X = hb.coefficients(x)
    fls, times = {}, {}
    for m in n_modes:
        start = time.perf_counter()
        fls[m] = floquet(hb, x, omega, n_modes=m)
        times[m] = time.perf_counter() - start
    # string-dominated: below 150 rad/s (the copy selected for the mode near 174 rad/s is
    # ambiguous and can flip with the last bits of the eigensolver)
    guesses = [lam for lam in fls[max(n_modes)].exponents if 0 < lam.imag < 150]
    exact = [t._exact_exponent(band, X, omega, lam, h) for lam in guesses]
    rows = {}
    for m in n_modes:
        d = [t._class_distance(e, fls[m].exponents, omega) for e in exact]
        re = []
        for e in exact:
            near = [abs(e.real - f.real) for f in fls[m].exponents
                    if t._class_distance(e, [f], omega) < 0.5]
            re.append(min(near) if near else np.nan)
        rows[m] = {"max_dlambda": float(max(d)), "max_dRe": float(np.nanmax(re)),
                   "hill_s": times[m]}
    return {"radiation": radiation, "exact_decay_rates": sorted(-e.real for e in exact),
            "modes": rows}


def companion_timing(size: int, repeats: int = 3) -> dict:
    """Median seconds of the standard and the QZ companion eigenproblem at 2N = ``size``."""
    band = BandInAir(formulation="modal", n_modes=0, radiation="all", force=0.5, damping=0.01,
                     **COARSE)
    st = state_model(band)
    h = max(1, round((size / (2 * st.n_dof) - 1) / 2))
    hb = cb.HarmonicBalance(st, h)
    rng = np.random.default_rng(0)
    x = 1e-3 * rng.standard_normal(hb.size) * np.tile(st.dof_scale(), 2 * h + 1)
    jac, d1, d2 = (np.asarray(a.toarray() if hasattr(a, "toarray") else a)
                   for a in hill_matrices(hb, x, 0.25 * band.omega_l0))
    n = jac.shape[0]
    m = np.asarray(st.mass())

    def standard():
        return _companion_eig(jac, d1, d2, m)

    def qz():
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-jac, -d1]])
        b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), d2]])
        return sla.eig(a, b)

    def median(fn):
        out = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            out.append(time.perf_counter() - start)
        return float(np.median(out))

    return {"2N": 2 * n, "standard_s": median(standard), "qz_s": median(qz),
            "repeats": repeats}


def main(quick: bool = False) -> dict:
    OUT.mkdir(exist_ok=True)
    t = _tests()
    with threadpool_limits(1):
        # (quick: no time integration; tests/test_band_stability.py has the E = 0.1 GPa case)
        res = {"hill_vs_monodromy": [] if quick else [hill_vs_monodromy(t, 1e8),
                                                      hill_vs_monodromy(t, 1e9)]}
        modes = (5, 20) if quick else (5, 10, 20, 40, 80)
        res["mode_convergence"] = [mode_convergence(t, r, modes) for r in ("none", "all")]
        res["companion"] = companion_timing(400 if quick else 1700, 1 if quick else 3)
    for row in res["hill_vs_monodromy"]:
        print(f"E = {row['E']:.0e} Pa (integration {row['integration_s']:.1f} s): "
              + ", ".join(f"{k}: leading six {v['leading6']:.1e}, all {v['all']:.1e}"
                          for k, v in row.items() if k.startswith("H'")))
    for block in res["mode_convergence"]:
        print(f"radiation = {block['radiation']}: exact decay rates "
              + ", ".join(f"{r:.4f}" for r in block["exact_decay_rates"]))
        for m, r in block["modes"].items():
            print(f"  n_modes = {m:3d}: max |dlambda| = {r['max_dlambda']:.3g}, "
                  f"max |dRe lambda| = {r['max_dRe']:.3g}, Hill {r['hill_s']:.2f} s")
    c = res["companion"]
    print(f"companion eigenproblem at 2N = {c['2N']}: standard {c['standard_s']:.2f} s, "
          f"QZ {c['qz_s']:.2f} s (median of {c['repeats']}; ratio "
          f"{c['qz_s'] / c['standard_s']:.1f})")
    with open(OUT / ("band_stability_quick.json" if quick else "band_stability.json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    return res


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
