"""Parallel speed-up of a batch of backbones: 16 string velocities, 1 vs 2 workers (+ Dask).

Run from the repository root::

    python studies/benchmarks/bench_parallel.py              # full (~4 min idle)
    python studies/benchmarks/bench_parallel.py --dask       # also a Dask LocalCluster
    python studies/benchmarks/bench_parallel.py --smoke      # 4 small tasks (tests)

Each task is the adaptive backbone (A/L 0 -> ``amplitude``, steps of at most 0.05 in
ln a: about 150 points) of the vacuum string with ``n_elements`` elements at one velocity
V in 0.05..0.85. Every executor runs each task
with one BLAS thread (the default of :func:`contband.execution.run_tasks`), so the
arrays are compared bit for bit between 1 worker (in this process), 2 local worker
processes and, with ``--dask``, a 2-worker ``LocalCluster`` on 127.0.0.1. Wall times
include starting the workers; the variants are alternated ``repeats`` times and the
medians compared as ratios. The machine is shared: the load average (``os.getloadavg``)
is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import contband as cb
from contband.execution import Task, run_tasks

FULL = {"count": 16, "n_elements": 24, "amplitude": 0.01, "repeats": 3}
SMOKE = {"count": 4, "n_elements": 8, "amplitude": 0.005, "repeats": 1}
#: Dense output (about 150 points per backbone), as for a surface to be interpolated.
STEP = cb.StepOptions(ds=0.02, ds_min=1e-7, ds_max=0.05, max_points=400)


def tasks(count: int, n_elements: int, amplitude: float, eps2: float | None = None
          ) -> list[Task]:
    """One backbone task per velocity (``eps2``: [KL09]'s criterion instead of tol)."""
    extra = {} if eps2 is None else {"eps2": eps2}
    return [Task(cb.backbone, {"system": cb.VacuumString(velocity=float(v),
                                                         n_elements=n_elements),
                               "amplitude": (0.0, amplitude), "step": STEP, **extra},
                 name=f"V={v:.4f}")
            for v in np.linspace(0.05, 0.85, count)]


def same_bits(a, b) -> bool:
    """Every point's unknowns, tangent and parameter identical."""
    return len(a) == len(b) and all(
        len(x) == len(y) and all(np.array_equal(p.u, q.u) and np.array_equal(p.tangent,
                                                                              q.tangent)
                                 and p.lam == q.lam for p, q in zip(x.points, y.points))
        for x, y in zip(a, b))


def thread_bits(n_elements: int = 12, amplitude: float = 0.01, dense: bool = False) -> float:
    """Largest change of F between 1 and 2 BLAS threads on two string backbones."""
    batch = tasks(2, n_elements, amplitude)
    if not dense:
        batch = [Task(t.function, {k: v for k, v in t.kwargs.items() if k != "step"}, t.name)
                 for t in batch]
    one, two = run_tasks(batch, threads=1), run_tasks(batch, threads=2)
    return max(float(np.max(np.abs(a.column("F") - b.column("F")))) if len(a) == len(b)
               else float("inf") for a, b in zip(one, two))


def main(count=16, n_elements=32, amplitude=0.01, repeats=3, dask=False, eps2=None) -> dict:
    """Time the variants; return medians, speed-up and the bitwise comparisons.

    Also the bound that the slowest task puts on any schedule: ``sum / max`` of the
    task times of the 1-worker run (measured per task in that run).
    """
    load0 = os.getloadavg()
    batch = tasks(count, n_elements, amplitude, eps2)
    variants = {"1 worker": {"workers": 1}, "2 workers": {"workers": 2}}
    times: dict[str, list[float]] = {k: [] for k in variants}
    results = {}
    client = None
    if dask:
        from contband.execution import dask_client
        ctx = dask_client(workers=2)
        client = ctx.__enter__()
        variants["dask 2 workers"] = {"executor": client}
        times["dask 2 workers"] = []
    try:
        for _ in range(repeats):
            for name, kw in variants.items():
                t0 = time.perf_counter()
                results[name] = run_tasks(batch, **kw)
                times[name].append(time.perf_counter() - t0)
    finally:
        if client is not None:
            ctx.__exit__(None, None, None)
    med = {k: statistics.median(v) for k, v in times.items()}
    # each branch's elapsed time (its last point) in the 1-worker run
    cost = [float(b.points[-1].data.get("elapsed", np.nan)) for b in results["1 worker"]]
    out = {"medians": med, "task_seconds": cost,
           "bound": float(np.sum(cost) / np.max(cost)), "times": times,
           "load_before": load0, "load_after": os.getloadavg(),
           "speedup": med["1 worker"] / med["2 workers"],
           "points": sum(len(b) for b in results["1 worker"]),
           "success": all(b.success for b in results["1 worker"])}
    for name in variants:
        out[f"bits {name}"] = same_bits(results["1 worker"], results[name])
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--dask", action="store_true")
    ap.add_argument("--n-elements", type=int, default=None, help="string elements")
    ap.add_argument("--eps2", type=float, default=None,
                    help="[KL09]'s criterion instead of the default tol = 1e-4")
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args()
    params = dict(SMOKE if args.smoke else FULL)
    for key in ("n_elements", "repeats"):
        if getattr(args, key) is not None:
            params[key] = getattr(args, key)
    r = main(**params, dask=args.dask, eps2=args.eps2)
    print(f"{params['count']} backbones (n_elements={params['n_elements']}, A/L 0.."
          f"{params['amplitude']}), {r['points']} points, all reached the end: {r['success']}")
    print(f"load average before {r['load_before'][0]:.2f}, after {r['load_after'][0]:.2f} "
          f"(2 cores)")
    for k, v in r["medians"].items():
        runs = ", ".join(f"{t:.2f}" for t in r["times"][k])
        print(f"  {k:15s} median {v:7.2f} s  (runs {runs})  same bits as 1 worker: "
              f"{r['bits ' + k]}")
    print(f"speed-up 2 workers / 1 worker: {r['speedup']:.2f}x")
    c = r["task_seconds"]
    print(f"task times {min(c):.2f} .. {max(c):.2f} s (sum {sum(c):.1f} s): the slowest task "
          f"bounds any 2-worker schedule to a speed-up of {min(2.0, r['bound']):.2f}x")
    print(f"BLAS threads 2 vs 1 change F by up to {thread_bits():.1e} (default steps), "
          f"{thread_bits(dense=True):.1e} (dense steps): why threads=1 is the default")
