"""The structured Newton step (issue 16, item 4): its cost, and what chord steps save.

``step``
    One Newton step, factorize + solve of the bordered Jacobian, on FE strings: dense LAPACK
    getrf, the level-by-level LU (``Factorization(..., levels=)``, what the continuers
    use) and SuperLU in the same banded order (what the sparse path did before); one BLAS
    thread, medians of repeats, ratios within the run.
``curve``
    The full band formulation on curve AB ([KL09] Fig. 3, ``bench_table1.py``'s model at
    mesh level 1, 8 harmonics): this tree with chord steps (the default), this tree with
    full Newton (``NewtonOptions(chord=False)``) and another source tree (``--against``,
    e.g. ``git archive 6326777``, main before the structured Newton step of issue 16), each
    in its own process, alternating. The pressure blocks are solved through their pencil's
    eigenvectors (``_core/pencil.py``). Measured 2026-12-24 (a08cf18), 3 rounds, load
    1.4-2.0: chord 11.9 s CPU (216 factorizations), full Newton 10.4 s (280), 6326777
    46.9 s (280), base / chord 3.94 (rounds 3.42-4.18; at b4f56eb, load 3.1: 11.4 s against
    40.7 s, 3.58, rounds 3.45-4.11); special points to 7e-13 of full Newton's.
``model``
    How often the step control's model of the Newton iteration count
    (``continuation.chord._newton_count``) gives the count full Newton takes, over the
    steps of four branches (Duffing, the string backbone, two coupled Duffing oscillators,
    the condensed band).

Run from the repository root::

    python studies/benchmarks/bench_newton.py step
    python studies/benchmarks/bench_newton.py curve --against /tmp/base [--rounds 1]
    python studies/benchmarks/bench_newton.py model
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time
import timeit

import numpy as np
from threadpoolctl import threadpool_limits

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "studies/benchmarks"))


def median_time(fn, repeats: int = 7, min_time: float = 0.05) -> float:
    """Median CPU time of ``fn`` (the process's: the other sessions' load counts less)."""
    fn()
    number = 1
    clock = time.process_time
    while timeit.timeit(fn, number=number, timer=clock) < min_time and number < 1 << 14:
        number *= 2
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeats,
                                           timer=clock)) / number


def _state(hb, amplitude: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.concatenate([[1.0], np.repeat(np.arange(1, hb.n_harmonics + 1), 2)])
    return (amplitude * rng.standard_normal((2 * hb.n_harmonics + 1, hb.n_dof))
            / k[:, None] ** 2).ravel()


def step(repeats: int) -> list[dict]:
    """Factorize + solve of the bordered Jacobian of FE strings, three ways."""
    import contband as cb
    from contband._core.linalg import Factorization, bordered

    rows = []
    with threadpool_limits(1):
        for n_el, h in ((12, 16), (12, 32), (24, 16), (48, 8), (48, 16)):
            s = cb.VacuumString(velocity=0.5, n_elements=n_el)
            sparse, dense = (cb.HarmonicBalance(s, h, sparse=v) for v in (True, False))
            x = _state(sparse, 0.005)
            w = 0.8 * s.frequency_scale()
            row = np.random.default_rng(1).standard_normal(sparse.size + 1)
            ev = sparse.evaluate(x, w, jacobian=True)
            a = bordered(ev.jac_x, ev.dr_domega, row)
            ad = bordered(dense.evaluate(x, w, jacobian=True).jac_x, ev.dr_domega, row)
            b = np.append(ev.residual, 0.0)
            order, levels = sparse.factor_order(), sparse.factor_levels()
            variants = {
                "dense": lambda: Factorization(ad.copy(), overwrite=True).solve(b),
                "levels": lambda: Factorization(a, order=order, levels=levels).solve(b),
                "banded": lambda: Factorization(a, order=order).solve(b),
            }
            ref = variants["dense"]()
            err = max(np.abs(v() - ref).max() / np.abs(ref).max() for v in variants.values())
            t = {k: median_time(v, repeats) for k, v in variants.items()}
            rows.append(dict(n_el=n_el, H=h, size=sparse.size, err=err, **t))
    print(f"Newton step (factorize + solve), ms CPU, 1 BLAS thread, median of {repeats}; "
          f"load {os.getloadavg()[0]:.2f}")
    head = (f"{'elements':>8}{'H':>4}{'size':>7}{'dense':>9}{'levels':>9}{'banded':>9}"
            f"{'dense/levels':>14}{'banded/levels':>15}{'agree':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['n_el']:>8}{r['H']:>4}{r['size']:>7}{1e3 * r['dense']:>9.2f}"
              f"{1e3 * r['levels']:>9.2f}{1e3 * r['banded']:>9.2f}"
              f"{r['dense'] / r['levels']:>14.2f}{r['banded'] / r['levels']:>15.2f}"
              f"{r['err']:>9.1e}")
    return rows


CURVE = r"""
import json, sys, time
sys.path.insert(0, sys.argv[2] + "/studies/benchmarks")
from threadpoolctl import threadpool_limits
import contband as cb
import bench_table1 as bt
kw = {}
if sys.argv[1] == "newton":
    kw["newton"] = cb.NewtonOptions(chord=False)
with threadpool_limits(1):
    s = bt.make_system("full", "none", 1)
    t0, c0 = time.perf_counter(), time.process_time()
    br = cb.forced_response(s, bt.frequency_range(s, (0.22, float(sys.argv[3]))), harmonics=8,
                            **kw)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
c = br.settings.get("counters", {})
print(json.dumps({"time": dt, "cpu": cpu, "points": len(br),
                  "factorizations": c.get("n_factorizations"),
                  "special": [[p.label, p.lam, p.data["amplitude"]] for _, p in br.special()]}))
"""


#: End of the frequency range of curve AB (F = omega / omega_l0; ``--end`` for a part).
F_END = 0.31


def _curve_run(tree: pathlib.Path, variant: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CURVE, variant, str(tree), str(F_END)],
                         env=env, cwd="/",
                         capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["load"] = os.getloadavg()[0]
    return res


def curve(against: pathlib.Path | None, rounds: int) -> dict:
    """Curve AB of the full formulation: chord, full Newton, and another tree."""
    runs = [("chord", ROOT, "chord"), ("newton", ROOT, "newton")]
    if against is not None:
        runs.append(("base", against, "chord"))
    res = collections.defaultdict(list)
    for _ in range(rounds):
        for name, tree, variant in runs:
            res[name].append(_curve_run(tree, variant))
            r = res[name][-1]
            print(f"  {name:7s} {r['time']:7.1f} s (CPU {r['cpu']:.1f} s)  {r['points']} points  "
                  f"{r['factorizations']} factorizations  load {r['load']:.1f}", flush=True)
    med = {k: statistics.median(r["time"] for r in v) for k, v in res.items()}
    cpu = {k: statistics.median(r["cpu"] for r in v) for k, v in res.items()}
    print(f"\nfull formulation, curve AB, level 1, H = 8 (median of {rounds}; wall and "
          "CPU time of the process):")
    for k, v in med.items():
        print(f"  {k:7s} {v:7.1f} s  ({v / med['chord']:.2f} x chord)   CPU {cpu[k]:7.1f} s  "
              f"({cpu[k] / cpu['chord']:.2f} x chord)")
    ref = res["newton"][0]["special"]
    for k, v in res.items():
        sp = v[0]["special"]
        dl = max(abs(a[1] / b[1] - 1) for a, b in zip(sp, ref))
        da = max(abs(a[2] / b[2] - 1) for a, b in zip(sp, ref))
        print(f"  {k:7s} special points {[s[0] for s in sp]}: frequency to {dl:.1e}, "
              f"amplitude to {da:.1e} of full Newton's")
    return dict(median=med, cpu=cpu, runs=dict(res))


def model() -> dict:
    """Newton's iteration count against the step control's model of it, step by step."""
    import bench_table1 as bt

    import contband as cb
    from contband.continuation import _base
    from contband.systems.coupled_duffing import CoupledDuffing

    rows = []
    orig = _base.Continuer._newton

    def spy(self, problem, z0, row, w, chord=None):
        z, it = orig(self, problem, z0, row, w, chord)
        if self.newton.chord or self._locating or row is None or z is None:
            return z, it
        saved = (self.newton, self.n_residual, self.n_jacobian, self.n_factorizations,
                 self._last_lu, self._step_iterations)
        self.newton = cb.NewtonOptions(chord=True)
        z2, _ = orig(self, problem, z0, row, w, None)
        if z2 is not None and self._step_iterations is not None:
            rows.append((it, self._step_iterations))
        (self.newton, self.n_residual, self.n_jacobian, self.n_factorizations,
         self._last_lu, self._step_iterations) = saved
        return z, it

    newton = cb.NewtonOptions(chord=False)
    _base.Continuer._newton = spy
    try:
        with threadpool_limits(1):
            cb.forced_response(cb.Duffing(c=0.1, k3=1.0, force=0.1), (0.5, 2.5), harmonics=7,
                               newton=newton)
            cb.backbone(cb.VacuumString(velocity=0.5, n_elements=24), (0.0, 0.02),
                        harmonics=8, max_points=60, newton=newton)
            cb.forced_response(CoupledDuffing(kc=0.1, force=0.1, c=0.02), (0.8, 2.0),
                               harmonics=9, newton=newton)
            s = bt.make_system("decomposed", "none", 0)
            cb.forced_response(s, bt.frequency_range(s), harmonics=8, newton=newton)
    finally:
        _base.Continuer._newton = orig
    diff = collections.Counter(m - n for n, m in rows)
    print(f"model - Newton's count over {len(rows)} steps: "
          + ", ".join(f"{k:+d}: {v} ({100 * v / len(rows):.0f} %)"
                      for k, v in sorted(diff.items())))

    def decision(k: int) -> str:  # the step control's (default target of 4 iterations)
        return "grow" if k < 4 else ("shrink" if k > 6 else "keep")

    wrong = sum(decision(m) != decision(n) for n, m in rows)
    print(f"different step-control decisions (grow / keep / shrink): {wrong} of {len(rows)}")
    return dict(diff=dict(diff), steps=len(rows), decisions_differ=wrong)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("step", "curve", "model"))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--against", type=pathlib.Path, default=None)
    ap.add_argument("--end", type=float, default=F_END, help="curve AB up to this F")
    a = ap.parse_args()
    F_END = a.end
    if a.what == "step":
        step(a.repeats)
    elif a.what == "curve":
        curve(a.against, a.rounds)
    else:
        model()
