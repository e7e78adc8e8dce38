"""What estimated FFT plans cost: HB evaluations with FFTW_ESTIMATE against FFTW_MEASURE plans.

Run from the repository root::

    python studies/benchmarks/bench_fft_planning.py [--repeats 7] [--elements 12,48]

contband plans its transforms with ``FFTW_ESTIMATE`` (:mod:`contband.discretizations._fft`):
a measured plan times candidate algorithms and may pick another one in the next run, whose
rounding differs (results not reproducible bit for bit). This script times, in one process
and alternating the variants, ``HarmonicBalance.evaluate`` (residual only, and residual +
Jacobian) of the vacuum string (V = 0.5) at several H, with the plans built by each planner
(the plan cache cleared between variants), and the transforms alone; it prints medians and
the ratios MEASURE / ESTIMATE. BLAS on one thread (threadpoolctl).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import timeit

import numpy as np
import pyfftw
from threadpoolctl import threadpool_limits

sys.path.insert(0, os.path.dirname(__file__))

from bench_hb import residual_only, state_at  # noqa: E402

import contband  # noqa: E402
from contband.discretizations import _fft  # noqa: E402
from contband.discretizations.harmonic_balance import HarmonicBalance  # noqa: E402

VARIANTS = ("FFTW_ESTIMATE", "FFTW_MEASURE")


def _use(effort: str) -> None:
    _fft.PLANNER_EFFORT = effort
    _fft._thread_plans.cache_clear()
    pyfftw.forget_wisdom()


def _per_call(fn, number: int) -> float:
    return timeit.timeit(fn, number=number) / number


def _number(fn, min_time: float = 0.05) -> int:
    fn()
    n = 1
    while _per_call(fn, n) * n < min_time and n < 1 << 16:
        n *= 2
    return n


def case(system, h: int, repeats: int, n_elements: int) -> dict:
    hb = HarmonicBalance(system, h, sparse=False)
    x, w = state_at(hb, n_elements)
    m = hb.n_dof
    data = np.random.default_rng(0).standard_normal((hb.n_time, 2 * m))
    spec = _fft.rfft(data)
    work = {"residual": lambda: residual_only(hb, x, w),
            "residual+jacobian": lambda: hb.evaluate(x, w, jacobian=True),
            "rfft+irfft": lambda: _fft.irfft(_fft.rfft(data) + spec, hb.n_time)}
    times = {(k, v): [] for k in work for v in VARIANTS}
    numbers = {}
    for _ in range(repeats):
        for v in VARIANTS:  # alternate the planners within each repeat
            _use(v)
            for k, fn in work.items():
                numbers.setdefault(k, _number(fn))
                times[k, v].append(_per_call(fn, numbers[k]))
    _use("FFTW_ESTIMATE")
    row = {"H": h, "n_time": hb.n_time, "size": hb.size}
    for k in work:
        est = statistics.median(times[k, "FFTW_ESTIMATE"])
        mea = statistics.median(times[k, "FFTW_MEASURE"])
        row[k] = (est, mea, mea / est)
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--elements", default="12")
    ap.add_argument("--harmonics", default="4,8,16,32")
    args = ap.parse_args(argv)
    print(f"load before {os.getloadavg()[0]:.2f} (2 cores shared); medians of {args.repeats}")
    with threadpool_limits(1):
        for ne in (int(e) for e in args.elements.split(",")):
            system = contband.VacuumString(velocity=0.5, n_elements=ne)
            for h in (int(v) for v in args.harmonics.split(",")):
                r = case(system, h, args.repeats, ne)
                cells = "  ".join(f"{k} {v[0] * 1e6:7.1f} / {v[1] * 1e6:7.1f} us ({v[2]:.2f})"
                                  for k, v in r.items() if isinstance(v, tuple))
                print(f"n_elements {ne:3d} H {h:2d} (N = {r['n_time']:3d}, {r['size']:5d} "
                      f"unknowns): ESTIMATE / MEASURE, ratio M/E:  {cells}", flush=True)
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
