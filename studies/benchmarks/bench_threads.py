"""No oversubscription: contband in a default environment against one BLAS thread.

Each case runs as a fresh process (a) in the *default* environment, with none of
``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` set (OpenBLAS would start
one thread per core), and (b) with all three set to 1, while a separate process keeps one
core busy (``while True: pass``, stopped at the end). Alternating (a) and (b), medians of the
wall times. Cases:

* **fig3**: the CLI on [KL09] Fig. 3 curve AB, decomposed formulation:
  ``contband response band --set velocity=0.5 --set force=0.5 --set damping=0.5
  --frequency 0.22:0.31 --harmonics 8``;
* **chain**: the 20-DOF chain (``chain.py``) at H = 5 and H = 15 (a dense 621 x 621 LU per
  Newton step) from a Python script (it is a user-defined model, not a CLI model);
* **LU loop**: 200 LUs of a 621 x 621 matrix with scipy alone, and the same inside
  ``contband._core.threads.solving`` (the policy an analysis applies): where the machine
  punishes the default thread count, and that the policy removes it.

``--against TREE`` runs the default-environment case once more with another source tree
on ``PYTHONPATH`` (e.g. ``git archive e2962bb | tar -x -C /tmp/base``), which shows what the
thread policy removes. Run from the repository root::

    python studies/benchmarks/bench_threads.py [--repeats 3] [--against /tmp/base]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

FIG3 = ["-m", "contband.cli", "response", "band", "--set", "velocity=0.5", "--set", "force=0.5",
        "--set", "damping=0.5", "--frequency", "0.22:0.31", "--harmonics", "8", "--quiet"]


def chain(h: int) -> list[str]:
    return ["-c", (
        "import sys; sys.path.insert(0, %r)\n"
        "import contband as cb\n"
        "from chain import Chain, FREQUENCY\n"
        "b = cb.forced_response(Chain(), FREQUENCY, harmonics=%d)\n"
        "print(len(b), b.message)\n") % (str(ROOT / "studies" / "benchmarks"), h)]


def lu_loop(policy: bool) -> list[str]:
    """200 LUs of a 621 x 621 matrix (the chain's at H = 15), bare or under the policy."""
    body = ("import numpy as np, scipy.linalg as sla\n"
            "a = np.random.default_rng(0).random((621, 621)) + 621 * np.eye(621)\n"
            "def run():\n"
            "    for _ in range(200):\n"
            "        sla.lu_factor(a)\n")
    if policy:
        body += ("from contband._core import threads\n"
                 "with threads.solving(621, False):\n    run()\n")
    else:
        body += "run()\n"
    return ["-c", body]


CASES = {"fig3": FIG3, "chain H=5": chain(5), "chain H=15": chain(15),
         "LU loop": lu_loop(False), "LU policy": lu_loop(True)}


def env(one_thread: bool, tree: pathlib.Path = ROOT) -> dict:
    e = {k: v for k, v in os.environ.items() if k not in VARS}
    e["PYTHONPATH"] = str(tree)
    if one_thread:
        e.update({v: "1" for v in VARS})
    return e


def wall(args: list[str], environment: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=environment, cwd=str(ROOT), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(repeats: int = 3, against: pathlib.Path | None = None) -> dict:
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    out = {}
    try:
        time.sleep(1.0)
        for name, args in CASES.items():
            t = {"default": [], "one thread": []}
            for _ in range(repeats):
                t["default"].append(wall(args, env(False)))
                t["one thread"].append(wall(args, env(True)))
            row = {k: statistics.median(v) for k, v in t.items()}
            if against is not None and name != "LU policy":  # the policy is not in a base
                row["base default"] = wall(args, env(False, against))
                row["base one thread"] = wall(args, env(True, against))
            out[name] = row
    finally:
        busy.kill()
        busy.wait()
    print(f"wall time [s], one core kept busy by another process, medians of {repeats}; "
          f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.2f}")
    for name, row in out.items():
        ratio = row["default"] / row["one thread"]
        extra = ""
        if "base default" in row:
            extra = (f"   base tree: default {row['base default']:.2f}, one thread "
                     f"{row['base one thread']:.2f} "
                     f"({row['base default'] / row['base one thread']:.1f}x)")
        print(f"  {name:10s} default {row['default']:7.2f}  one thread {row['one thread']:7.2f}  "
              f"ratio {ratio:.2f} (target <= 1.2){extra}")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--against", type=pathlib.Path, default=None)
    args = parser.parse_args()
    main(args.repeats, args.against)
