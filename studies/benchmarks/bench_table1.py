"""[KL09] Table 1: cost of the forced response curve AB (Fig. 3) per fluid formulation.

The band in air at V = 0.5, 8 harmonics (fixed), mid-span point force near the
fundamental, traced with :func:`contband.forced_response` for each formulation
(``full``, ``decomposed``, ``modal`` with all modes) with and without radiation damping.

The paper gives no force. We use ``FORCE`` = 0.5 N with a mass-proportional structural
damping ``DAMPING`` = 0.5 N s/m^2 (without it the curve without radiation damping is
unbounded: the closed air box is lossless). On the coarse mesh this gives a peak of
A/L ~ 0.01 near F ~ 0.27 (backbone at A/L = 0.01: F = 0.269 on mesh level 0), see
``studies/benchmarks/README.md``. "With radiation" means ``radiation="all"`` (all six
outer faces absorbing, [KL09] Eq. 4).

Usage::

    python studies/benchmarks/bench_table1.py --quick           # mesh level 0, smoke test
    python studies/benchmarks/bench_table1.py                   # mesh level 1 (2872 DOFs)
    python studies/benchmarks/bench_table1.py --no-table --levels 0 1 2 3   # cost vs DOFs
    python studies/benchmarks/bench_table1.py --profile         # cProfile decomposed + full

BLAS is pinned to one thread. Timings are medians of ``--repeats`` runs; the ``full``
formulation is run once (``--full-repeats``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

import contband
from contband._core import scope
from contband._core.linalg import Factorization, bordered
from contband.analyses.response import linear_guess
from contband.discretizations.harmonic_balance import HarmonicBalance
from contband.systems.fluid import band as band_module
from contband.systems.fluid.band import BandInAir

VELOCITY = 0.5
HARMONICS = 8
FORCE = 0.5  # N, mid-span point force amplitude
DAMPING = 0.5  # N s/m^2, mass-proportional structural damping
F_RANGE = (0.22, 0.31)  # non-dimensional frequency range of curve AB (F = omega/omega_l0)
RADIATION_ON = "all"
PAPER = {"full": 86873.0, "decomposed": 862.0, "modal": 84.0, "modal_analysis": 294.0}
TARGETS = {"full": 60.0, "decomposed": 5.0, "modal": 3.0}


class _Counter:
    """Counts HarmonicBalance.evaluate calls (residual / Jacobian evaluations)."""

    def __init__(self) -> None:
        self.residual = 0
        self.jacobian = 0
        self._orig = HarmonicBalance.evaluate

    def __enter__(self):
        orig, counter = self._orig, self

        def evaluate(hb, x, omega, *args, **kwargs):
            if kwargs.get("jacobian", False) or (args and args[0] is True):
                counter.jacobian += 1
            else:
                counter.residual += 1
            return orig(hb, x, omega, *args, **kwargs)

        HarmonicBalance.evaluate = evaluate
        return self

    def __exit__(self, *exc):
        HarmonicBalance.evaluate = self._orig


def make_system(formulation: str, radiation: str, level: int, **extra) -> BandInAir:
    """The Table 1 model (V = 0.5, force and damping as documented above)."""
    # the paper's mesh layout (one element across the band, 2872 DOFs at level 1 against
    # [KL09]'s 2860), not the graded default: Table 1 compares costs at the paper's size
    values = dict(velocity=VELOCITY, force=FORCE, damping=DAMPING, mesh_level=level,
                  formulation=formulation, radiation=radiation, fluid_mesh="paper")
    values.update(extra)
    return BandInAir(**values)


def frequency_range(system: BandInAir, f_range=F_RANGE) -> tuple[float, float]:
    """Angular frequency range of curve AB."""
    return f_range[0] * system.omega_l0, f_range[1] * system.omega_l0


#: Table rows: (formulation, extra parameters). ``modal-diag`` is the paper's modal row
#: with radiation (diagonal modal damping, [KL09] Eq. 23, an approximation).
VARIANTS = {"full": ("full", {}), "decomposed": ("decomposed", {}), "modal": ("modal", {}),
            "modal-diag": ("modal", {"modal_damping": "diagonal"})}


def run_curve(formulation: str, radiation: str, level: int, f_range=F_RANGE,
              report_at=(), **extra):
    """One traced curve AB. Returns (branch, modal_time, solve_time, counter)."""
    band_module._modes.cache_clear()  # the modal analysis is part of what we time
    # and so is building the reduced fluid bases: the caller runs each curve in a fresh
    # run (contband._core.scope), whose bases are built from nothing
    t0 = time.perf_counter()
    system = make_system(formulation, radiation, level, **extra)
    t1 = time.perf_counter()
    with _Counter() as counter:
        branch = contband.forced_response(system, frequency_range(system, f_range),
                                          harmonics=HARMONICS, report_at=report_at,
                                          name=f"{formulation}_{radiation}")
    t2 = time.perf_counter()
    modal_time = (t1 - t0) if formulation == "modal" else 0.0
    return branch, modal_time, t2 - t1, counter


def table1(level: int, repeats: int, full_repeats: int, f_range=F_RANGE,
           formulations=("full", "decomposed", "modal", "modal-diag")) -> list[dict]:
    """Measure every (formulation, radiation) pair; returns one row per pair."""
    rows = []
    for radiation in ("none", RADIATION_ON):
        for form in formulations:
            n = full_repeats if form == "full" else repeats
            solves, modals = [], []
            if form == "modal-diag" and radiation == "none":
                continue  # without radiation there is no damping to approximate
            for _ in range(n):
                base, extra = VARIANTS[form]
                br, tm, ts, cnt = run_curve(base, radiation, level, f_range, **extra)
                solves.append(ts)
                modals.append(tm)
            amp = br.column("amplitude") if len(br) else np.array([np.nan])
            rows.append(dict(formulation=form, radiation=radiation, points=len(br),
                             n_res=cnt.residual, n_jac=cnt.jacobian,
                             iterations=int(br.column("iterations").sum()),
                             modal=statistics.median(modals), solve=statistics.median(solves),
                             repeats=n, max_amp=float(np.max(amp)),
                             F_peak=(float(br.column("F")[int(np.argmax(amp))]) if len(br)
                                     else float("nan")),
                             success=br.success, message=br.message))
            print(f"  done {form:10s} {radiation:5s} {rows[-1]['solve']:9.2f} s "
                  f"({len(br)} points, {br.message})", flush=True)
    return rows


def print_table(rows: list[dict], level: int, n_fluid: int) -> None:
    print(f"\nTable 1 (mesh_level {level}, {n_fluid} fluid DOFs, H = {HARMONICS}, "
          f"V = {VELOCITY}, force {FORCE} N, damping {DAMPING} N s/m^2)")
    hdr = (f"{'formulation':11s} {'rad':5s} {'pts':>4s} {'res':>5s} {'jac':>5s} "
           f"{'modal[s]':>9s} {'solve[s]':>9s} {'total[s]':>9s} {'speed-up':>9s} "
           f"{'max A/L':>8s} {'F_peak':>7s} {'target':>7s} {'met':>4s} {'paper[s]':>14s} n")
    print(hdr)
    print("-" * len(hdr))
    full = {r["radiation"]: r["solve"] for r in rows if r["formulation"] == "full"}
    for r in rows:
        total = r["modal"] + r["solve"]
        ref = full.get(r["radiation"])
        speed = f"{ref / total:9.1f}" if ref else f"{'-':>9s}"
        base = VARIANTS[r["formulation"]][0]
        target = TARGETS[base]
        paper = (f"{PAPER['modal_analysis']:.0f}+{PAPER['modal']:.0f}"
                 if base == "modal" else f"{PAPER[base]:.0f}")
        print(f"{r['formulation']:11s} {r['radiation']:5s} {r['points']:4d} {r['n_res']:5d} "
              f"{r['n_jac']:5d} {r['modal']:9.2f} {r['solve']:9.2f} {total:9.2f} {speed} "
              f"{r['max_amp']:8.5f} {r['F_peak']:7.4f} {target:7.0f} "
              f"{'yes' if total <= target else 'no':>4s} {paper:>14s} {r['repeats']}")
    print("res/jac: HarmonicBalance.evaluate calls without/with Jacobian (incl. the AFT "
          "of located events). Paper: Matlab R2007b, no radiation specified.")


def step_cost(level: int, radiation: str, repeats: int) -> dict:
    """Cost of one Newton step of the ``full`` formulation at ``level``.

    Evaluation with Jacobian, bordering, block-elimination factorization and one solve,
    at a state near the start of curve AB (medians of ``repeats``).
    """
    system = make_system("full", radiation, level)
    hb = HarmonicBalance(system, HARMONICS)
    omega = 0.26 * system.omega_l0
    x = linear_guess(hb, omega)
    row = np.append(np.where(x != 0.0, 1.0, 0.0), 1.0)
    times = {"evaluate": [], "factor": [], "solve": []}
    for i in range(repeats):
        w = omega * (1.0 + 1e-6 * (i + 1))
        t0 = time.perf_counter()
        ev = hb.evaluate(x, w, jacobian=True)
        t1 = time.perf_counter()
        lu = Factorization(bordered(ev.jac_x, ev.dr_domega, row), hb.factor_blocks())
        t2 = time.perf_counter()
        lu.solve(np.append(-ev.residual, 0.0))
        t3 = time.perf_counter()
        times["evaluate"].append(t1 - t0)
        times["factor"].append(t2 - t1)
        times["solve"].append(t3 - t2)
    out = {k: statistics.median(v) for k, v in times.items()}
    out.update(level=level, n_fluid=system.n_fluid, size=hb.size)
    return out


def scaling(levels, repeats: int, radiation: str, max_curve_level: dict) -> list[dict]:
    """Cost against the fluid DOF count: whole curve AB where affordable, else per step.

    ``max_curve_level`` gives, per formulation, the finest level whose whole curve is run:
    ``decomposed`` (basis LUs grow with the mesh), ``modal`` (all modes: a dense
    eigenproblem of a quarter of the fluid) and ``modal_200`` (200 modes with the static
    correction, sparse shift-invert). ``full`` is timed per Newton step at every level and
    as a whole curve up to its ``max_curve_level``.
    """
    rows = []
    for level in levels:
        for form in ("decomposed", "modal", "modal_200", "full"):
            if level > max_curve_level.get(form, -1):
                continue
            extra = {"n_modes": 200} if form == "modal_200" else {}
            try:
                with scope.run(fresh=True):  # the curve's own reduced bases, read after it
                    br, tm, ts, _ = run_curve("modal" if form == "modal_200" else form,
                                              radiation, level, **extra)
                    system = make_system("decomposed", radiation, level)
                    basis = band_module._basis(system._key)
            except MemoryError:
                print(f"  {form} level {level}: out of memory", flush=True)
                continue
            lus = size = ""
            if form == "decomposed":  # the run's basis (per fluid geometry and run)
                lus, size = basis.n_factorizations, basis.size
            rows.append(dict(kind="curve", formulation=form, level=level,
                             n_fluid=system.n_fluid, modal=tm, solve=ts, points=len(br),
                             success=br.success, lus=lus, basis=size))
            r = rows[-1]
            print(f"  curve {form:10s} level {level} ({r['n_fluid']} DOFs): modal {tm:.2f} s, "
                  f"solve {ts:.2f} s, {len(br)} points, {br.message}", flush=True)
        r = step_cost(level, radiation, repeats)
        r.update(kind="step", formulation="full")
        rows.append(r)
        print(f"  step full level {level} ({r['n_fluid']} DOFs, {r['size']} unknowns): "
              f"evaluate {r['evaluate']:.3f} s, factorize {r['factor']:.3f} s, "
              f"solve {r['solve']:.3f} s", flush=True)
    print(f"\nCost against fluid DOFs (radiation={radiation}, H = {HARMONICS})")
    for r in rows:
        if r["kind"] == "curve":
            print(f"{r['formulation']:10s} curve  n_fluid {r['n_fluid']:6d}: "
                  f"{r['modal'] + r['solve']:8.2f} s total ({r['modal']:.2f} modal), "
                  f"{r['points']} points, basis LUs {r['lus']}, basis size {r['basis']}")
        else:
            print(f"full       step   n_fluid {r['n_fluid']:6d}: evaluate {r['evaluate']:.3f}"
                  f" s, factorize {r['factor']:.3f} s, solve {r['solve']:.3f} s")
    for form in ("decomposed", "modal", "modal_200"):
        sel = [r for r in rows if r["kind"] == "curve" and r["formulation"] == form]
        if len(sel) >= 2:
            n = np.log([r["n_fluid"] for r in sel])
            t = np.log([r["modal"] + r["solve"] for r in sel])
            print(f"  exponent {form:10s} curve: {np.polyfit(n[-2:], t[-2:], 1)[0]:.2f} "
                  f"(last two levels)")
    sel = [r for r in rows if r["kind"] == "step"]
    if len(sel) >= 2:
        n = np.log([r["n_fluid"] for r in sel])
        for key in ("evaluate", "factor"):
            t = np.log([r[key] for r in sel])
            print(f"  exponent full step {key}: {np.polyfit(n[-2:], t[-2:], 1)[0]:.2f} "
                  f"(last two levels)")
    return rows


def profile(level: int, formulations=("decomposed", "full"), top: int = 18) -> None:
    """cProfile one curve per formulation (radiation on) and print the top entries."""
    for form in formulations:
        pr = cProfile.Profile()
        pr.enable()
        br, _, ts, _ = run_curve(form, RADIATION_ON, level)
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
        print(f"\n=== profile: {form}, radiation={RADIATION_ON}, level {level}: {ts:.1f} s, "
              f"{len(br)} points (sorted by own time)")
        print("\n".join(s.getvalue().splitlines()[:top + 12]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="mesh level 0, 1 repeat, short range")
    ap.add_argument("--level", type=int, default=1, help="mesh level of Table 1 (default 1)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--full-repeats", type=int, default=1)
    ap.add_argument("--no-full", action="store_true", help="skip the full formulation")
    ap.add_argument("--no-table", action="store_true", help="skip Table 1")
    ap.add_argument("--levels", type=int, nargs="*", default=None,
                    help="mesh levels of the per-step scaling study (e.g. 0 1 2)")
    ap.add_argument("--max-full-level", type=int, default=1,
                    help="finest level of a whole full curve in the scaling study")
    ap.add_argument("--max-modal-level", type=int, default=2,
                    help="all modes: dense eigenproblem of a quarter of the fluid")
    ap.add_argument("--max-decomposed-level", type=int, default=3)
    ap.add_argument("--scaling-radiation", default="none", choices=("none", RADIATION_ON))
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args(argv)
    level = 0 if args.quick else args.level
    repeats = 1 if args.quick else args.repeats
    f_range = (0.22, 0.232) if args.quick else F_RANGE
    forms = ("decomposed", "modal", "modal-diag") if args.no_full else tuple(VARIANTS)
    with threadpool_limits(1):
        if not args.no_table:
            rows = table1(level, repeats, args.full_repeats, f_range, forms)
            n_fluid = make_system("decomposed", "none", level).n_fluid
            print_table(rows, level, n_fluid)
            if not args.no_full:
                for rad in ("none", RADIATION_ON):
                    r = {x["formulation"]: x for x in rows if x["radiation"] == rad}
                    print(f"  points full/decomposed/modal ({rad}): {r['full']['points']}/"
                          f"{r['decomposed']['points']}/{r['modal']['points']}")
        if args.levels:
            scaling(args.levels, 1 if args.quick else 3, args.scaling_radiation,
                    {"decomposed": args.max_decomposed_level, "full": args.max_full_level,
                     "modal": args.max_modal_level, "modal_200": args.max_decomposed_level})
        if args.profile:
            profile(level)
    return 0


if __name__ == "__main__":
    sys.exit(main())
