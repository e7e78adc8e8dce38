"""Timing of the harmonic-balance evaluation, the Newton solve and full backbones.

Run from the repository root::

    python studies/benchmarks/bench_hb.py            # full run (~1-2 min)
    python studies/benchmarks/bench_hb.py --quick    # fewer repeats, smaller sweep
    python studies/benchmarks/bench_hb.py --profile  # add cProfile/phase breakdowns

BLAS is pinned to one thread (threadpoolctl). Every number is the median over
``repeats`` of the per-call time of a ``timeit`` loop, so variants are compared as ratios
measured in the same run. Measured:

(a) ``HarmonicBalance.evaluate`` residual-only and residual + Jacobian for the vacuum
    string (V = 0.5) with 12 elements (22 DOFs) at H in {4, 8, 16, 32}, and at H = 8 for
    n_elements in {12, 24, 48, 96}. The state is a converged backbone point
    (A/L = 0.01) padded with :meth:`HarmonicBalance.pad` plus small random higher
    harmonics, so every harmonic is populated;
(b) one dense LU (``scipy.linalg.lu_factor``) of the (size + 1) bordered Jacobian;
(c) the sparse path (``sparse=True`` evaluate + ``scipy.sparse.linalg.splu``) against
    the dense one, as ratios;
(d) a full adaptive backbone (A/L 0 -> 0.01) at V = 0.5 and V = 0.

Growth exponents are least-squares log-log slopes of time against H and n_elements.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import io
import os
import platform
import pstats
import statistics
import time
import timeit

import numpy as np
import scipy
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

import contband
from contband.discretizations.harmonic_balance import HarmonicBalance

TARGET_EVAL_H32 = 2e-3  # s, residual + Jacobian, 22 DOFs, H = 32
TARGET_BACKBONE = 5.0  # s, adaptive backbone V = 0.5, A/L 0 -> 0.01


# -- helpers --------------------------------------------------------------------------
def median_time(fn, repeats: int, min_time: float = 0.05) -> float:
    """Median per-call seconds of ``fn`` over ``repeats`` loops of >= ``min_time`` each."""
    fn()  # warm-up (FFT plans, caches)
    number = 1
    while True:
        t = timeit.timeit(fn, number=number)
        if t >= min_time or number >= 1 << 16:
            break
        number *= max(2, int(min_time / max(t, 1e-9)) + 1)
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeats)) / number


def slope(xs, ys) -> float:
    """Least-squares slope of log(ys) against log(xs)."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


_STATE_CACHE: dict[int, tuple[np.ndarray, float]] = {}


def realistic_state(n_elements: int, velocity: float = 0.5):
    """Coefficients (2-D, lowest harmonics) and omega of a converged backbone point A/L = 0.01."""
    if n_elements not in _STATE_CACHE:
        s = contband.VacuumString(velocity=velocity, n_elements=n_elements)
        br = contband.backbone(s, (0.0, 0.01), harmonics=4)
        p = br.points[-1]
        _STATE_CACHE[n_elements] = (np.asarray(p.coefficients), float(p.data["omega"]))
    return _STATE_CACHE[n_elements]


def state_at(hb: HarmonicBalance, n_elements: int, seed: int = 0) -> tuple[np.ndarray, float]:
    """Backbone point padded to ``hb.n_harmonics`` plus small random higher harmonics."""
    X, omega = realistic_state(n_elements)
    x = HarmonicBalance.pad(X, hb.n_dof, hb.n_harmonics)
    rng = np.random.default_rng(seed)
    scale = 1e-4 * np.max(np.abs(X))
    x2 = x.reshape(-1, hb.n_dof)
    x2[X.shape[0]:] += scale * rng.standard_normal(x2[X.shape[0]:].shape)
    return x, omega


def residual_only(hb: HarmonicBalance, x: np.ndarray, w: float):
    """The residual, computed (not the one kept from the last Jacobian evaluation)."""
    hb.__dict__.pop("_last", None)
    return hb.evaluate(x, w, jacobian=False)


def bordered_dense(jac: np.ndarray, col: np.ndarray, rng) -> np.ndarray:
    n = jac.shape[0]
    a = np.empty((n + 1, n + 1))
    a[:n, :n] = jac
    a[:n, n] = col
    a[n] = rng.standard_normal(n + 1)
    return a


def bordered_sparse(jac, col: np.ndarray, rng):
    n = jac.shape[0]
    row = rng.standard_normal(n + 1)
    return sp.bmat([[jac, sp.csr_matrix(col[:, None])],
                    [sp.csr_matrix(row[None, :n]), sp.csr_matrix(row[None, n:])]],
                   format="csc")


# -- (a) + (b) + (c) ------------------------------------------------------------------
def bench_h(h_values, repeats: int, n_elements: int = 12) -> list[dict]:
    rows = []
    rng = np.random.default_rng(1)
    system = contband.VacuumString(velocity=0.5, n_elements=n_elements)
    for h in h_values:
        hb = HarmonicBalance(system, h, sparse=False)
        hbs = HarmonicBalance(system, h, sparse=True)
        x, w = state_at(hb, n_elements)
        t_res = median_time(lambda: residual_only(hb, x, w), repeats)
        t_jac = median_time(lambda: hb.evaluate(x, w, jacobian=True), repeats)
        ev = hb.evaluate(x, w, jacobian=True)
        a = bordered_dense(ev.jac_x, ev.dr_domega, rng)
        t_lu = median_time(lambda: sla.lu_factor(a, check_finite=False), repeats)
        t_sjac = median_time(lambda: hbs.evaluate(x, w, jacobian=True), repeats)
        evs = hbs.evaluate(x, w, jacobian=True)
        err = float(np.max(np.abs(evs.jac_x.toarray() - ev.jac_x)))
        a_s = bordered_sparse(evs.jac_x, evs.dr_domega, rng)
        t_slu = median_time(lambda: spla.splu(a_s), repeats)
        rows.append(dict(H=h, n_dof=hb.n_dof, size=hb.size, n_time=hb.n_time,
                         res=t_res, jac=t_jac, lu=t_lu, sjac=t_sjac, slu=t_slu,
                         nnz=evs.jac_x.nnz, density=evs.jac_x.nnz / hb.size**2, err=err))
    return rows


def bench_elements(ne_values, repeats: int, h: int = 8) -> list[dict]:
    rows = []
    rng = np.random.default_rng(2)
    for ne in ne_values:
        system = contband.VacuumString(velocity=0.5, n_elements=ne)
        hb = HarmonicBalance(system, h, sparse=False)
        hbs = HarmonicBalance(system, h, sparse=True)
        x, w = state_at(hb, ne)
        t_res = median_time(lambda: residual_only(hb, x, w), repeats)
        t_jac = median_time(lambda: hb.evaluate(x, w, jacobian=True), repeats)
        ev = hb.evaluate(x, w, jacobian=True)
        a = bordered_dense(ev.jac_x, ev.dr_domega, rng)
        t_lu = median_time(lambda: sla.lu_factor(a, check_finite=False), repeats)
        t_sjac = median_time(lambda: hbs.evaluate(x, w, jacobian=True), repeats)
        evs = hbs.evaluate(x, w, jacobian=True)
        a_s = bordered_sparse(evs.jac_x, evs.dr_domega, rng)
        t_slu = median_time(lambda: spla.splu(a_s), repeats)
        rows.append(dict(ne=ne, n_dof=hb.n_dof, size=hb.size, res=t_res, jac=t_jac, lu=t_lu,
                         sjac=t_sjac, slu=t_slu, nnz=evs.jac_x.nnz))
    return rows


# -- (d) ------------------------------------------------------------------------------
def bench_backbone(velocity: float, repeats: int, harmonics="auto") -> dict:
    system = contband.VacuumString(velocity=velocity, n_elements=12)
    times, br = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        br = contband.backbone(system, (0.0, 0.01), harmonics=harmonics)
        times.append(time.perf_counter() - t0)
    hs = [p.data["harmonics"] for p in br.points]
    return dict(V=velocity, mode=str(harmonics), time=statistics.median(times),
                points=len(br.points),
                h_min=min(hs), h_max=max(hs),
                a_end=br.points[-1].data["amplitude"], F_end=br.points[-1].data["F"])


# -- profiles -------------------------------------------------------------------------
def phase_breakdown(h: int = 32, n_elements: int = 12, repeats: int = 5) -> list[tuple]:
    """Time the stages of ``evaluate(jacobian=True)`` by calling its building blocks."""
    from contband.discretizations.harmonic_balance import _rmul

    system = contband.VacuumString(velocity=0.5, n_elements=n_elements)
    hb = HarmonicBalance(system, h, sparse=False)
    x, w = state_at(hb, n_elements)
    X = hb.coefficients(x)
    Xd = hb._d @ X
    q, qd = hb._to_time(X), w * hb._to_time(Xd)
    dfdq, dfdqd = system.nonlinear_tangent(q, qd)
    blocks = hb._harmonic_jacobian(dfdq)
    jac0 = hb._linear_jacobian(w, 0.0)
    M, C, K = hb._m, hb._c, hb._k
    stages = [
        ("linear residual (D@X, 3x _rmul)",
         lambda: (w**2 * _rmul(hb._d2 @ X, M) + w * _rmul(Xd, C) + _rmul(X, K))),
        ("_to_time x2 (irfft)", lambda: (hb._to_time(X), hb._to_time(Xd))),
        ("system.nonlinear_force", lambda: system.nonlinear_force(q, qd)),
        ("_to_frequency (rfft)", lambda: hb._to_frequency(system.nonlinear_force(q, qd))),
        ("drdw/dr_dxi (_rmul x4)",
         lambda: (2 * w * _rmul(hb._d2 @ X, M) + _rmul(Xd, C), -w * _rmul(Xd, M))),
        ("_linear_jacobian (3x np.kron)", lambda: hb._linear_jacobian(w, 0.0)),
        ("system.nonlinear_tangent", lambda: system.nonlinear_tangent(q, qd)),
        ("_harmonic_jacobian (rfft + table gather)", lambda: hb._harmonic_jacobian(dfdq)),
        ("_add_pattern_blocks (fancy-index +=)",
         lambda: hb._add_pattern_blocks(jac0.copy(), blocks)),
        ("  (jac0.copy() alone, subtract)", lambda: jac0.copy()),
    ]
    out = [(name, median_time(fn, repeats)) for name, fn in stages]
    total = median_time(lambda: hb.evaluate(x, w, jacobian=True), repeats)
    out.append(("evaluate(jacobian=True) total", total))
    info = dict(r=2 * h + 1, n=hb.n_dof, nnz=len(hb._pr), size=hb.size,
                dfdqd=dfdqd is not None)
    return out, info


def cprofile(fn, n_lines: int = 25) -> str:
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(n_lines)
    return s.getvalue()


def backbone_fractions(velocity: float = 0.5) -> tuple[float, dict[str, tuple[float, int]]]:
    """Cumulative time of the main components of one adaptive backbone (cProfile)."""
    system = contband.VacuumString(velocity=velocity, n_elements=12)
    contband.backbone(system, (0.0, 0.01), harmonics="auto")  # warm-up
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    contband.backbone(system, (0.0, 0.01), harmonics="auto")
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof).stats
    want = {
        "HarmonicBalance.evaluate": ("harmonic_balance.py", "evaluate"),
        "HarmonicBalance.epsilon2": ("truncation.py", "epsilon2"),
        "tracer.point_data": ("tracer.py", "point_data"),
        "tracer.peak": ("tracer.py", "peak"),
        "Factorization.__init__ (LU)": ("linalg.py", "__init__"),
        "Factorization.solve": ("linalg.py", "solve"),
        "linalg.bordered": ("linalg.py", "bordered"),
        "scipy lu_factor": ("_decomp_lu.py", "lu_factor"),
        "HarmonicBalance.__init__": ("harmonic_balance.py", "__init__"),
        "linear_modes": ("linear.py", "linear_modes"),
    }
    out = {}
    total_prof = max(v[3] for v in st.values())  # cumulative of the outermost call
    for label, (fname, func) in want.items():
        cum, calls = 0.0, 0
        for (f, _, name), (_, nc, _, ct, _) in st.items():
            if f.endswith(fname) and name == func:
                cum += ct
                calls += nc
        out[label] = (cum, calls)
    return wall, total_prof, out


# -- main -----------------------------------------------------------------------------
def main(quick: bool = False, profile: bool = False) -> dict:
    repeats = 3 if quick else 7
    h_values = (4, 8, 16, 32)
    ne_values = (12, 24, 48) if quick else (12, 24, 48, 96)
    bb_repeats = 1 if quick else 3
    with threadpool_limits(1):
        rows_h = bench_h(h_values, repeats)
        rows_e = bench_elements(ne_values, repeats)
        rows_b = [bench_backbone(v, bb_repeats) for v in (0.5, 0.0)]
        # the adaptive run raises H where the error estimate exceeds 1e-4 (the default
        # tolerance); a fixed H = 32 run shows the cost when high harmonics are needed
        rows_b.append(bench_backbone(0.5, 1, harmonics=32))
        prof_out = None
        if profile:
            prof_out = dict(phases=phase_breakdown(32, 12, repeats),
                            bb=backbone_fractions(0.5))
            sys32 = contband.VacuumString(velocity=0.5, n_elements=12)
            hb32 = HarmonicBalance(sys32, 32, sparse=False)
            x32, w32 = state_at(hb32, 12)
            prof_out["eval_cprofile"] = cprofile(
                lambda: [hb32.evaluate(x32, w32, jacobian=True) for _ in range(200)], 20)

    cpu = platform.processor() or platform.machine()
    print(f"contband HB benchmark  {datetime.date.today()}  {cpu}"
          f"  cpus={os.cpu_count()}  numpy {np.__version__}  scipy {scipy.__version__}"
          f"  fft={HarmonicBalance(contband.VacuumString(), 4).metadata()['fft']}"
          f"  1 BLAS thread, median of {repeats}")
    print("\n(a-c) VacuumString V=0.5, 12 elements (22 DOFs); times in ms per call")
    head = (f"{'H':>3}{'size':>6}{'N_t':>5}{'res':>9}{'res+jac':>9}{'jac only':>9}"
            f"{'LU(n+1)':>9}{'eval+LU':>9}{'sp eval':>9}{'splu':>9}{'sp/dense':>9}"
            f"{'nnz%':>7}")
    print(head)
    print("-" * len(head))
    for r in rows_h:
        dense, sparse = r["jac"] + r["lu"], r["sjac"] + r["slu"]
        print(f"{r['H']:>3}{r['size']:>6}{r['n_time']:>5}{1e3 * r['res']:>9.3f}"
              f"{1e3 * r['jac']:>9.3f}{1e3 * (r['jac'] - r['res']):>9.3f}{1e3 * r['lu']:>9.3f}"
              f"{1e3 * dense:>9.3f}{1e3 * r['sjac']:>9.3f}{1e3 * r['slu']:>9.3f}"
              f"{sparse / dense:>9.2f}{100 * r['density']:>7.1f}")
    print(f"    max |J_sparse - J_dense| over H: {max(r['err'] for r in rows_h):.1e}")
    hs = [r["H"] for r in rows_h]
    print("    log-log slope vs H:  res %.2f  res+jac %.2f  LU %.2f  sparse eval %.2f  splu %.2f"
          % (slope(hs, [r["res"] for r in rows_h]), slope(hs, [r["jac"] for r in rows_h]),
             slope(hs, [r["lu"] for r in rows_h]), slope(hs, [r["sjac"] for r in rows_h]),
             slope(hs, [r["slu"] for r in rows_h])))
    hs2 = [r["H"] for r in rows_h if r["H"] >= 8]
    sub = [r for r in rows_h if r["H"] >= 8]
    print("    slope vs H (H>=8):   res %.2f  res+jac %.2f  LU %.2f"
          % (slope(hs2, [r["res"] for r in sub]), slope(hs2, [r["jac"] for r in sub]),
             slope(hs2, [r["lu"] for r in sub])))
    r32 = next(r for r in rows_h if r["H"] == 32)
    best = min(r32["jac"], r32["sjac"])
    print(f"    target res+jac at H=32 <= {1e3 * TARGET_EVAL_H32:.1f} ms: dense "
          f"{1e3 * r32['jac']:.3f} ms, sparse {1e3 * r32['sjac']:.3f} ms -> "
          f"{'MET' if best <= TARGET_EVAL_H32 else 'NOT MET'} (ratio {best / TARGET_EVAL_H32:.2f})")
    a = np.ones((r32["size"], r32["size"]))
    t_fill = median_time(lambda: a.fill(1.0), repeats)
    print(f"    memory bandwidth: writing the dense {r32['size']}^2 Jacobian once takes "
          f"{1e3 * t_fill:.3f} ms ({a.nbytes / t_fill / 1e9:.1f} GB/s), the bound of any dense "
          "assembly")

    print("\n(a-c) element sweep at H=8, V=0.5; times in ms per call")
    head = (f"{'n_el':>5}{'DOFs':>6}{'size':>6}{'res':>9}{'res+jac':>9}{'LU(n+1)':>9}"
            f"{'eval+LU':>9}{'sp eval':>9}{'splu':>9}{'sp/dense':>9}")
    print(head)
    print("-" * len(head))
    for r in rows_e:
        dense, sparse = r["jac"] + r["lu"], r["sjac"] + r["slu"]
        print(f"{r['ne']:>5}{r['n_dof']:>6}{r['size']:>6}{1e3 * r['res']:>9.3f}"
              f"{1e3 * r['jac']:>9.3f}{1e3 * r['lu']:>9.3f}{1e3 * dense:>9.3f}"
              f"{1e3 * r['sjac']:>9.3f}{1e3 * r['slu']:>9.3f}{sparse / dense:>9.2f}")
    ne = [r["ne"] for r in rows_e]
    print("    log-log slope vs n_elements:  res %.2f  res+jac %.2f  LU %.2f  sparse eval %.2f"
          "  splu %.2f"
          % (slope(ne, [r["res"] for r in rows_e]), slope(ne, [r["jac"] for r in rows_e]),
             slope(ne, [r["lu"] for r in rows_e]), slope(ne, [r["sjac"] for r in rows_e]),
             slope(ne, [r["slu"] for r in rows_e])))

    print(f"\n(d) backbone, 12 elements, A/L 0 -> 0.01, median of {bb_repeats} (fixed H=32: 1 run)")
    for r in rows_b:
        ok = "MET" if r["time"] <= TARGET_BACKBONE else "NOT MET"
        print(f"    V={r['V']:<4} H={r['mode']:<5}{r['time']:7.3f} s  points={r['points']:3d}  "
              f"H in [{r['h_min']}, {r['h_max']}]  A/L_end={r['a_end']:.4f}  F_end={r['F_end']:.4f}"
              f"  (target {TARGET_BACKBONE:.0f} s: {ok})")

    if prof_out is not None:
        phases, info = prof_out["phases"]
        total = phases[-1][1]
        print(f"\nPhase breakdown of evaluate(jacobian=True), H=32, 22 DOFs "
              f"(r=2H+1={info['r']}, tangent nnz={info['nnz']}, size={info['size']}, "
              f"velocity tangent={'yes' if info['dfdqd'] else 'no'}):")
        for name, t in phases:
            print(f"    {name:<44}{1e3 * t:8.3f} ms  {100 * t / total:5.1f} %")
        print("\ncProfile of 200 x evaluate(jacobian=True) at H=32 (cumulative):")
        print(prof_out["eval_cprofile"])
        wall, tot, fr = prof_out["bb"]
        print(f"Backbone V=0.5 profile: wall {wall:.3f} s (under cProfile), profiled total "
              f"{tot:.3f} s")
        for label, (cum, calls) in fr.items():
            print(f"    {label:<32}{cum:8.3f} s  {100 * cum / tot:5.1f} %  calls={calls}")
    return dict(h=rows_h, elements=rows_e, backbone=rows_b)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, smaller sweep")
    parser.add_argument("--profile", action="store_true",
                        help="also print the H=32 phase breakdown and the backbone profile")
    args = parser.parse_args()
    main(quick=args.quick, profile=args.profile)
