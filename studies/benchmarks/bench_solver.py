"""Dense or sparse: the cost of one Newton iteration, and where ``HarmonicBalance`` switches.

One Newton iteration = evaluate the residual and the Jacobian, border it
(:func:`~contband._core.bordered.bordered`), factorize (:class:`Factorization`) and solve.
Three variants per model and harmonic count, one BLAS thread, medians of repeats:

* dense: LAPACK ``getrf`` of the dense bordered Jacobian;
* sparse, banded order: SuperLU in the DOF-major order (``HarmonicBalance.factor_order``:
  the harmonics of each DOF together, the DOFs in reverse Cuthill-McKee order);
* sparse, COLAMD: SuperLU's own ordering (what the sparse path did before).

Models: the 20-DOF chain with modal damping (dense C: every DOF coupled through the
damping) and with stiffness-proportional damping (tridiagonal C), chains of 60 masses, and
the vacuum string with 12 and 48 elements. The last column is the automatic choice
(``HarmonicBalance(system, H).sparse``) and whether it is the faster variant. Run::

    python studies/benchmarks/bench_solver.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import timeit

import numpy as np
from threadpoolctl import threadpool_limits

import contband as cb
from contband._core.linalg import Factorization, bordered

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from chain import Chain  # noqa: E402


def median_time(fn, repeats: int = 5, min_time: float = 0.05) -> float:
    fn()
    number = 1
    while timeit.timeit(fn, number=number) < min_time and number < 1 << 14:
        number *= 2
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeats)) / number


def state(hb: cb.HarmonicBalance, amplitude: float, seed: int = 0) -> np.ndarray:
    """Coefficients decaying like 1/k^2 with the given size: every harmonic populated."""
    rng = np.random.default_rng(seed)
    r = 2 * hb.n_harmonics + 1
    k = np.concatenate([[1.0], np.repeat(np.arange(1, hb.n_harmonics + 1), 2)])
    return (amplitude * rng.standard_normal((r, hb.n_dof)) / k[:, None] ** 2).ravel()


def iteration(hb: cb.HarmonicBalance, x: np.ndarray, omega: float, order) -> callable:
    row = np.random.default_rng(1).standard_normal(hb.size + 1)

    def run():
        ev = hb.evaluate(x, omega, jacobian=True)
        a = bordered(ev.jac_x, ev.dr_domega, row)
        lu = Factorization(a, overwrite=True, order=order)
        return lu.solve(np.append(ev.residual, 0.0))
    return run


def measure(system, h: int, amplitude: float, omega: float, repeats: int) -> dict:
    dense = cb.HarmonicBalance(system, h, sparse=False)
    sparse = cb.HarmonicBalance(system, h, sparse=True)
    auto = cb.HarmonicBalance(system, h)
    x = state(dense, amplitude)
    # the same solution from every variant (the orders are exact)
    s0 = iteration(dense, x, omega, None)()
    s1 = iteration(sparse, x, omega, sparse.factor_order())()
    s2 = iteration(sparse, x, omega, None)()
    err = max(np.abs(s1 - s0).max(), np.abs(s2 - s0).max()) / np.abs(s0).max()
    t = {"dense": median_time(iteration(dense, x, omega, None), repeats),
         "banded": median_time(iteration(sparse, x, omega, sparse.factor_order()), repeats),
         "colamd": median_time(iteration(sparse, x, omega, None), repeats)}
    best = min(t, key=t.get)
    chosen = "banded" if auto.sparse else "dense"
    return dict(size=dense.size, **t, best=best, chosen=chosen, err=err,
                ok=t[chosen] <= 1.15 * t[best] or chosen == best)


def main(quick: bool = False) -> list[dict]:
    repeats = 3 if quick else 5
    models = [
        ("chain 20, modal C", Chain(), 0.3, 0.153),
        ("chain 20, stiffness C", Chain(damping="stiffness"), 0.3, 0.153),
        ("chain 60, stiffness C", Chain(n=60, damping="stiffness"), 0.3, 0.052),
        ("string 12 el.", cb.VacuumString(velocity=0.5), 0.005, 0.8),
        ("string 48 el.", cb.VacuumString(velocity=0.5, n_elements=48), 0.005, 0.8),
    ]
    hs = (3, 5, 9, 15) if quick else (3, 5, 9, 15, 21, 32)
    rows = []
    with threadpool_limits(1):
        for name, system, amp, w in models:
            w = w * system.frequency_scale()
            for h in hs:
                if name.startswith("string 48") and h > 16:
                    continue
                r = measure(system, h, amp, w, repeats)
                rows.append(dict(model=name, H=h, **r))
    print(f"Newton iteration (evaluate + border + LU + solve), ms, 1 BLAS thread, "
          f"median of {repeats}; load {os.getloadavg()[0]:.2f}")
    head = (f"{'model':24s}{'H':>4}{'size':>7}{'dense':>10}{'banded':>10}{'COLAMD':>10}"
            f"{'auto':>8}{'ok':>4}{'agree':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['model']:24s}{r['H']:>4}{r['size']:>7}{1e3 * r['dense']:>10.3f}"
              f"{1e3 * r['banded']:>10.3f}{1e3 * r['colamd']:>10.3f}{r['chosen']:>8}"
              f"{'y' if r['ok'] else 'n':>4}{r['err']:>9.1e}")
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    main(parser.parse_args().quick)
