"""Per-point cost of a forced response (B1), this tree against another source tree.

B1: forced Duffing oscillator c = 0.1, k3 = 1, force = 0.1, Omega 0.5 -> 2.5, H = 7 fixed
(45 points with two folds). Each variant runs in its own Python process (``PYTHONPATH``
set to the tree), one BLAS thread, alternating between the trees so that both see the
same machine load; the per-point cost is the median time over the repeats divided by the
number of points (CPU time of the process). Run from the repository root::

    python studies/benchmarks/bench_points.py --against /tmp/base   # e.g. git archive e2962bb
    python studies/benchmarks/bench_points.py --profile             # where this tree spends it

``git archive e2962bb | tar -x -C /tmp/base`` makes the base tree.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

WORKER = r"""
import json, sys, time
from threadpoolctl import threadpool_limits
import contband as cb
s = cb.Duffing(c=0.1, k3=1.0, force=0.1)
times = []
with threadpool_limits(1):
    cb.forced_response(s, (0.5, 2.5), harmonics=7)  # warm-up
    for _ in range(int(sys.argv[1])):
        t0 = time.process_time()  # CPU time: less sensitive to the other sessions
        b = cb.forced_response(s, (0.5, 2.5), harmonics=7)
        times.append(time.process_time() - t0)
print(json.dumps({"times": times, "points": len(b),
                  "labels": [p.label for p in b.points if p.label],
                  "folds": [p.lam for p in b.points if p.label == "LP"]}))
"""


def run_tree(tree: pathlib.Path, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", WORKER, str(repeats)], env=env, cwd="/",
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(against: pathlib.Path, rounds: int = 5, repeats: int = 10) -> dict:
    """Median per-point cost of both trees, alternating ``rounds`` times."""
    res = {"this": [], "base": []}
    info = {}
    for _ in range(rounds):
        for key, tree in (("this", ROOT), ("base", against)):
            r = run_tree(tree, repeats)
            res[key] += [t / r["points"] for t in r["times"]]
            info[key] = r
    med = {k: statistics.median(v) for k, v in res.items()}
    return dict(per_point=med, ratio=med["base"] / med["this"], info=info)


def profile() -> None:
    import cProfile
    import pstats

    from threadpoolctl import threadpool_limits

    import contband as cb

    s = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    with threadpool_limits(1):
        cb.forced_response(s, (0.5, 2.5), harmonics=7)
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(20):
            cb.forced_response(s, (0.5, 2.5), harmonics=7)
        prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(20)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=pathlib.Path, help="source tree to compare with")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    if args.profile:
        profile()
    if args.against:
        out = compare(args.against, args.rounds)
        load = os.getloadavg()
        print(f"B1 forced Duffing, H = 7, {out['info']['this']['points']} points "
              f"(base: {out['info']['base']['points']}); load {load[0]:.2f}")
        for k in ("this", "base"):
            print(f"  {k:5s} per point {1e3 * out['per_point'][k]:.3f} ms  "
                  f"labels {out['info'][k]['labels']}  folds "
                  f"{[round(f, 10) for f in out['info'][k]['folds']]}")
        print(f"  base / this = {out['ratio']:.2f}  (target >= 2)")
