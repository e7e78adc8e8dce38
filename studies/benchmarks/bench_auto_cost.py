"""What ``harmonics="auto"`` costs against the smallest fixed H that is as accurate (issue 16).

For each case the features of the branch -- amplitude maxima (AM), folds (LP) and located
levels (UZ, EP): frequency, amplitude and Fourier coefficients of each, the three parts
of the accuracy contract -- are compared with a converged reference (a fixed H well
above what auto uses). The *smallest sufficient* fixed H (column ``H``) is the smallest
count whose features all agree with the reference within the tolerance (``TOL = 1e-4``,
relative); auto (defaults, no harmonic argument) and that H are then timed in one run,
interleaved, one BLAS thread, medians of the repeats (CPU time of the process), and the
ratio printed. Target:
auto / smallest sufficient H <= 1.5 on every case. Column ``H FA`` is the smallest count
that meets the tolerance in frequency and amplitude only (the coefficients can need more
harmonics, e.g. the string near its 1:3 resonance), ``vs FA`` the ratio against it.

Cases: the 20-DOF chain of ``chain.py`` (B3); a user-written chain different from it (8
masses, grounded cubic springs, stiffness-proportional damping, force on mass 3); the
forced Duffing oscillator and the conservative Duffing backbone; the string backbone
(the paper's 12-element band in vacuum) at V = 0.2, 0.5 and 0.9; the modal band in air,
forced (``--band``, slower).

Run from the repository root::

    python studies/benchmarks/bench_auto_cost.py              # every case but the band
    python studies/benchmarks/bench_auto_cost.py --band       # also the modal band
    python studies/benchmarks/bench_auto_cost.py --only chain20 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

import contband as cb
from contband import Excitation, LinearDerivative, Parameter, System

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from chain import FREQUENCY, Chain  # noqa: E402

TOL = 1e-4
FEATURES = ("AM", "LP", "UZ", "EP")


class UserChain(System):
    """8 unit masses on grounded springs k_g x + k3 x^3, coupled by linear springs k_c.

    Damping proportional to the stiffness (zeta on mode 1), the force F cos(Omega t) on
    mass 3. Not the chain of ``chain.py``: the nonlinearity is local to each mass.
    """

    name = "user_chain"
    parameters = (Parameter("n", 8, kind="int", lower=2), Parameter("kg", 1.0),
                  Parameter("kc", 0.6), Parameter("k3", 0.8), Parameter("zeta", 0.02),
                  Parameter("force", 0.12))
    continuable = ("force",)

    def __init__(self, **values) -> None:
        super().__init__(**values)
        n = self.p["n"]
        d = np.eye(n) - np.eye(n, k=1)
        d = d[:-1]
        self._k = self.p["kg"] * np.eye(n) + self.p["kc"] * d.T @ d
        w1 = np.sqrt(np.linalg.eigvalsh(self._k)[0])
        self._c = 2.0 * self.p["zeta"] / w1 * self._k

    @property
    def n_dof(self) -> int:
        return self.p["n"]

    def mass(self):
        return np.eye(self.n_dof)

    def damping(self):
        return self._c

    def stiffness(self):
        return self._k

    def nonlinear_force(self, q, qd):
        return self.p["k3"] * q**3

    @property
    def tangent_pattern(self):
        i = np.arange(self.n_dof)
        return i, i

    def nonlinear_tangent(self, q, qd):
        return 3.0 * self.p["k3"] * q**2, None

    def excitation(self):
        f = np.zeros(self.n_dof)
        f[2] = self.p["force"]
        return (Excitation(1, f),)

    def linear_derivative(self, name):
        f = np.zeros(self.n_dof)
        f[2] = 1.0
        return LinearDerivative(dexcitation=(Excitation(1, f),))

    def amplitude_dof(self) -> int:
        return 2


def cases(band: bool) -> dict:
    """name -> ``run(harmonics)`` (``None``: the defaults, no harmonic argument)."""
    def forced(system, rng):
        return lambda h: (cb.forced_response(system, rng) if h is None
                          else cb.forced_response(system, rng, harmonics=h))

    def backbone(system, rng, **kw):
        return lambda h: (cb.backbone(system, rng, **kw) if h is None
                          else cb.backbone(system, rng, harmonics=h, **kw))

    levels = dict(report_at=(0.0025, 0.005, 0.0078))
    out = {"chain20": forced(Chain(), FREQUENCY),
           "user_chain": forced(UserChain(), (0.8, 1.5)),
           "duffing_forced": forced(cb.Duffing(c=0.05, force=0.1), (0.5, 2.0)),
           "duffing_backbone": backbone(cb.Duffing(k3=1.0), (0.01, 10.0),
                                        report_at=(0.1, 1.0, 3.0))}
    for v in (0.2, 0.5, 0.9):
        out[f"string_V{v}"] = backbone(cb.VacuumString(velocity=v), (0.0, 0.01), **levels)
    if band:
        # curve AB of [KL09] Fig. 3 with the modal air (the README's response band line)
        b = cb.BandInAir(formulation="modal", velocity=0.5, damping=0.5, force=0.5)
        out["band_modal"] = forced(b, (0.22 * b.frequency_scale(), 0.31 * b.frequency_scale()))
    return out


def features(branch) -> list[tuple[str, float, float, np.ndarray]]:
    """(label, frequency, amplitude, coefficients) of every located feature, in path order."""
    scale = 1.0 / np.asarray(branch.context["holder"]["problem"].hb.system.dof_scale(), float)
    return [(p.label, float(p.data["frequency"]), float(p.data["amplitude"]),
             p.coefficients * scale) for p in branch.points if p.label in FEATURES]


def deviation(branch, ref, coefficients: bool = True) -> float:
    """Largest relative difference of the features (inf if they do not correspond).

    Frequency and amplitude, and with ``coefficients`` the Fourier coefficients (DOF-scaled
    norm, the harmonics beyond the smaller count taken as zero): the three parts of the
    accuracy contract.
    """
    a, b = features(branch), features(ref)
    if [x[0] for x in a] != [x[0] for x in b]:
        return float("inf")
    errs = []
    for x, y in zip(a, b):
        e = max(abs(x[1] / y[1] - 1), abs(x[2] / y[2] - 1) if y[2] else abs(x[2]))
        if coefficients:
            rows = max(x[3].shape[0], y[3].shape[0])
            xa, ya = (np.pad(v, ((0, rows - v.shape[0]), (0, 0))) for v in (x[3], y[3]))
            size = np.linalg.norm(ya)
            e = max(e, np.linalg.norm(xa - ya) / size if size else np.linalg.norm(xa))
        errs.append(e)
    return max(errs, default=0.0)


def timed(fn):
    # CPU time of this process (one BLAS thread): on the shared machine the wall time also
    # counts the other sessions' share of the cores, the CPU time much less
    t0 = time.process_time()
    out = fn()
    return out, time.process_time() - t0


def smallest_sufficient(run, ref, h_ref: int, coefficients: bool):
    """The smallest fixed H whose features meet the tolerance, and the deviations seen."""
    devs = {}
    for h in range(2, h_ref):
        devs[h] = deviation(run(h), ref, coefficients)
        if devs[h] <= TOL:
            return h, devs
    return None, devs


def study(name: str, run, repeats: int) -> dict:
    auto, _ = timed(lambda: run(None))
    h_auto = int(auto.column("harmonics").max())
    h_ref = max(16, h_auto + 8)
    ref = run(h_ref)
    smallest, devs = smallest_sufficient(run, ref, h_ref, coefficients=True)
    h_fa, _ = smallest_sufficient(run, ref, h_ref, coefficients=False)
    if smallest is None:
        return dict(name=name, smallest=None, h_ref=h_ref, auto_dev=deviation(auto, ref))
    variants = {"auto": lambda: run(None), "fixed": lambda: run(smallest)}
    if h_fa is not None and h_fa != smallest:
        variants["fa"] = lambda: run(h_fa)
    times = {k: [] for k in variants}
    for _ in range(repeats):  # interleaved: every variant sees the same load
        for k, fn in variants.items():
            out, t = timed(fn)
            times[k].append(t)
            if k == "auto":
                auto = out
    med = {k: statistics.median(v) for k, v in times.items()}
    hs = auto.column("harmonics")
    return dict(name=name, smallest=smallest, h_fa=h_fa, h_ref=h_ref,
                auto_dev=deviation(auto, ref), fixed_dev=devs[smallest],
                t_auto=med["auto"], t_fixed=med["fixed"], ratio=med["auto"] / med["fixed"],
                ratio_fa=med["auto"] / med.get("fa", med["fixed"]),
                h_auto=(int(hs.min()), int(hs.max())), points=len(auto),
                met=auto.settings["accuracy"]["met"], status=auto.status.name,
                below=devs.get(smallest - 1, float("nan")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--band", action="store_true", help="also the modal band in air")
    parser.add_argument("--only", default=None, help="one case by name")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    todo = cases(args.band)
    if args.only:
        todo = {args.only: todo[args.only]}
    print(f"harmonics='auto' against the smallest sufficient fixed H (tol {TOL:g}); "
          f"load {os.getloadavg()[0]:.1f}, medians of {args.repeats}, one BLAS thread")
    print(f"{'case':>17} {'H auto':>8} {'H':>3} {'H FA':>4} {'H ref':>5} {'dev auto':>9} "
          f"{'dev H':>9} {'dev H-1':>9} {'t auto':>8} {'t H':>8} {'ratio':>6} {'vs FA':>6}"
          "  status")
    ratios = []
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, run in todo.items():
            r = study(name, run, args.repeats)
            if r["smallest"] is None:
                print(f"{name:>17}  no fixed H < {r['h_ref']} meets the tolerance "
                      f"(auto {r['auto_dev']:.1e})")
                continue
            ratios.append(r["ratio"])
            print(f"{name:>17} {r['h_auto'][0]:>3}-{r['h_auto'][1]:<4} {r['smallest']:>3} "
                  f"{r['h_fa'] or '-':>4} {r['h_ref']:>5} {r['auto_dev']:9.1e} "
                  f"{r['fixed_dev']:9.1e} {r['below']:9.1e} {r['t_auto']:8.3f} "
                  f"{r['t_fixed']:8.3f} {r['ratio']:6.2f} {r['ratio_fa']:6.2f}  "
                  f"{r['status']}{'' if r['met'] else ' (flagged)'}", flush=True)
    if ratios:
        print(f"largest ratio {max(ratios):.2f} (target <= 1.5); load now "
              f"{os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
