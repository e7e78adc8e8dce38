"""Neutral-mode tracking: the cost of one tracking step and of the rotating-wave branch.

A tracking step (:func:`contband.systems.modal.neutral_modes` with ``near``) needs the
eigenpairs nearest to a predicted eigenvalue. Variants, on the transverse block of a
string at V = 1.4 and T = 0.7 m v^2 (a point of the rotating-wave branch), timed in one
run as medians of repeats (CPU time of the process, one BLAS thread):

* ``qz+vec``: the QZ of the companion pencil with every eigenvector (the path before);
* ``dense``: all eigenvalues of the Cholesky-reduced standard problem, eigenvectors of
  the ``count`` nearest by inverse iteration on :math:`Q(\\lambda)` (the path now);
* ``arnoldi``: shift-invert Arnoldi on the pencil (the path above ``DENSE_LIMIT``).

With ``--tracks``, whole tracks with each path (``DENSE_LIMIT`` forced either way), which
is what sets ``DENSE_LIMIT``: ARPACK's number of products depends on the spectrum (more
with the air's added mass), so one step is not representative. Then end to end, the old
path against the new one (the old one by calling the QZ path of
``neutral_modes`` for every dense step): ``Loaded(Mesh(96)).value("F14", 1.9)`` and
``rotating_wave(BandInAir(velocity=1.4, n_elements=48), 0.01)``, with the relative
difference of their results. Run from the repository root (about 3 minutes)::

    python studies/benchmarks/bench_mode_tracking.py [--sizes 23,47,95,191] [--repeats 7]
        [--tracks 64,96,128] [--no-end-to-end]

(``--tracks`` adds a minute or more per size: the air's added mass and both paths.)
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

import contband as cb
from contband.systems import modal


def string_matrices(n_dof: int, velocity: float = 1.4, share: float = 0.7):
    """(M, G, K) of the rotating-wave branch: string of ``n_dof + 1`` elements at T."""
    s = cb.VacuumString(velocity=velocity, n_elements=n_dof + 1)
    w = np.asarray(s.w_dofs)
    m, g = s.mass()[np.ix_(w, w)], s.damping()[np.ix_(w, w)]
    t0 = float(s.p["tension"])
    lap = s.stiffness()[np.ix_(w, w)] / (t0 * (1.0 - velocity**2))
    mv2 = velocity**2 * t0
    return m, 0.5 * (g - g.T), (share * mv2 - mv2) * lap


def median_cpu(fn, repeats: int) -> float:
    """Median CPU time of ``fn()`` (s), after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return float(np.median(times))


#: ``DENSE_LIMIT`` before (the old Arnoldi path above it is not reproduced here).
OLD_DENSE_LIMIT = 200


@contextlib.contextmanager
def old_path():
    """Every step up to :data:`OLD_DENSE_LIMIT` DOFs through the QZ with all eigenvectors,
    as before (``neutral_modes`` without ``near``)."""
    new = modal.neutral_modes

    def qz(m, c, k, rtol, near=None, count=8):
        if near is not None and m.shape[0] > OLD_DENSE_LIMIT:
            return new(m, c, k, rtol, near, count)
        return new(m, c, k, rtol)

    modal.neutral_modes = qz
    try:
        yield
    finally:
        modal.neutral_modes = new


@contextlib.contextmanager
def dense_limit(value: int):
    """``DENSE_LIMIT`` set to ``value`` (0: every tracking step by Arnoldi)."""
    old, modal.DENSE_LIMIT = modal.DENSE_LIMIT, value
    try:
        yield
    finally:
        modal.DENSE_LIMIT = old


def per_call(sizes, repeats: int) -> None:
    """One tracking step at each size: the three variants and their ratios."""
    print(f"one tracking step (median of {repeats}, CPU ms; load "
          f"{os.getloadavg()[0]:.1f})")
    print(f"{'n':>5} {'qz+vec':>9} {'dense':>9} {'arnoldi':>9} {'qz/dense':>9} "
          f"{'arnoldi/dense':>14}")
    for n in sizes:
        m, c, k = string_matrices(n)
        lam, _, neu = modal.neutral_modes(m, c, k, 1e-8)
        near = 1.001 * np.sort(lam[neu].imag)[0] * 1j
        t_qz = median_cpu(lambda: modal.neutral_modes(m, c, k, 1e-8), repeats)
        with dense_limit(max(n, modal.DENSE_LIMIT)):
            t_new = median_cpu(lambda: modal.neutral_modes(m, c, k, 1e-8, near=near),
                               repeats)
        with dense_limit(0):
            t_arn = median_cpu(lambda: modal.neutral_modes(m, c, k, 1e-8, near=near),
                               max(3, repeats // 2))
        print(f"{n:5d} {1e3 * t_qz:9.2f} {1e3 * t_new:9.2f} {1e3 * t_arn:9.2f} "
              f"{t_qz / t_new:9.2f} {t_arn / t_new:14.2f}")


def tracks(elements) -> None:
    """Whole tracks by the dense path and by Arnoldi: CPU time, calls and their ratio."""
    from contband.systems.fluid.band import BandInAir
    from contband.systems.string.rotating_wave import rotating_wave_branch

    print(f"\nwhole tracks, Arnoldi / dense (CPU s; load {os.getloadavg()[0]:.1f})")
    for ne in elements:
        vac = cb.VacuumString(velocity=1.4, n_elements=ne)
        band = BandInAir(velocity=1.4, n_elements=ne)
        band.static_added_mass()
        cases = {"rotating-wave branch, air": lambda: rotating_wave_branch(band)["F"][-1],
                 "rotating-wave branch, vacuum": lambda: rotating_wave_branch(vac)["F"][-1],
                 "mode 2 followed to V = 2, vacuum":
                     lambda: vac.with_params(velocity=2.0).linear_mode(2)[0]}
        for name, fn in cases.items():
            out = {}
            for limit in (10**9, 0):
                with dense_limit(limit):
                    t = time.process_time()
                    f = fn()
                    out[limit] = (time.process_time() - t, f)
            (td, fd), (ta, fa) = out[10**9], out[0]
            print(f"{ne:4d} el. ({ne - 1} DOFs) {name}: dense {td:.2f} s, Arnoldi {ta:.2f} s, "
                  f"Arnoldi/dense {ta / td:.2f}; results differ by {abs(fa / fd - 1):.1e}")


def end_to_end(repeats: int) -> None:
    """The loading section's F14 on 96 elements and the 48-element rotating wave."""
    from contband.analyses.supercritical import rotating_wave
    from contband.paper.loading_study import Loaded, Mesh
    from contband.systems.fluid.band import BandInAir

    loaded = Loaded(Mesh(96))
    band = BandInAir(velocity=1.4, n_elements=48)
    band.static_added_mass()  # the fluid's added mass is not what is measured
    cases = {
        "Loaded(Mesh(96)).value('F14', 1.9)": lambda: loaded._value("F14", 1.9),
        "rotating_wave(BandInAir(velocity=1.4, n_elements=48), 0.01)['F']":
            lambda: float(rotating_wave(band, 0.01)["F"]),
    }
    print(f"\nend to end (median of {repeats} rounds, old and new alternating, CPU s)")
    for name, fn in cases.items():
        old_t, new_t = [], []
        for _ in range(repeats):
            with old_path():
                t = time.process_time()
                f_old = fn()
                old_t.append(time.process_time() - t)
            t = time.process_time()
            f_new = fn()
            new_t.append(time.process_time() - t)
        to, tn = float(np.median(old_t)), float(np.median(new_t))
        print(f"{name}: old {to:.2f} s, new {tn:.2f} s, old/new {to / tn:.2f} "
              f"(load {os.getloadavg()[0]:.1f}); F old {f_old!r}, new {f_new!r}, "
              f"relative difference {abs(f_new / f_old - 1):.1e}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="23,47,95,191")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--tracks", default="", help="element counts, e.g. 48,96,128")
    ap.add_argument("--no-end-to-end", action="store_true")
    args = ap.parse_args()
    warnings.simplefilter("ignore", modal.ComplexFrequencyWarning)
    with threadpool_limits(1):
        per_call([int(x) for x in args.sizes.split(",")], args.repeats)
        if args.tracks:
            tracks([int(x) for x in args.tracks.split(",")])
        if not args.no_end_to_end:
            end_to_end(args.rounds)


if __name__ == "__main__":
    main()
