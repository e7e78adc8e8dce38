"""What epsilon2 and the error estimate of harmonics="auto" measure: calibration study.

For branches traced with a fixed harmonic count H, every few points are compared with the
branch converged in H (the same point re-solved with ``H_ref`` harmonics on the hyperplane
normal to the branch, i.e. its nearest point on the converged branch). The *true error*
of a point is the largest of the relative changes of frequency, of the reported amplitude
and of the Fourier coefficients (:func:`contband.analyses.error_estimate.relative_changes`).
It is compared with

* ``epsilon2`` ([KL09]'s criterion, :meth:`HarmonicBalance.epsilon2`): the out-of-band
  residual mapped through the linear dynamic stiffness, relative to the retained harmonics;
* the error estimate of ``auto`` (:func:`contband.analyses.error_estimate.estimate_error`): one
  Newton step with :math:`H' = H + \\max(2, \\lfloor H/2\\rfloor)` harmonics normal to
  the branch.

Cases: the conservative Duffing backbone (k = k3 = 1, a to 10), the forced Duffing
oscillator (B1: c = 0.1, F = 0.1), the 20-DOF chain (B3, 1 % modal damping) and the
vacuum string at V = 0.5 (12 elements to A/L = 0.01; 48 elements to A/L = 0.004, below its
internal resonance). Writes ``output/calibration.txt``. Usage::

    python studies/harmonic_accuracy/run.py            # about 3 min
    python studies/harmonic_accuracy/run.py --quick    # Duffing only, seconds (tested)
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib

import numpy as np
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.tracer import (
    estimate_error,
    make_continuer,
    more_harmonics,
    point_epsilon2,
    relative_changes,
)

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"


def _chain():
    spec = importlib.util.spec_from_file_location(
        "chain", HERE.parent / "benchmarks" / "chain.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.Chain(), mod.FREQUENCY


def cases(quick: bool):
    duff = cb.Duffing(k3=1.0)
    forced = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    out = [("Duffing backbone", h, 31, lambda h: cb.backbone(duff, (0.01, 10.0), harmonics=h))
           for h in (3, 5, 7)]
    out += [("forced Duffing (B1)", h, 31,
             lambda h: cb.forced_response(forced, (0.5, 2.5), harmonics=h)) for h in (3, 5)]
    if quick:
        return out[:2]
    chain, freq = _chain()
    out += [("20-DOF chain (B3)", h, 21, lambda h: cb.forced_response(chain, freq, harmonics=h))
            for h in (5, 7, 9, 13)]
    s12 = cb.VacuumString(velocity=0.5)
    s48 = cb.VacuumString(velocity=0.5, n_elements=48)
    out += [("string 12 el., A/L 0.01", h, 24,
             lambda h: cb.backbone(s12, (0.0, 0.01), harmonics=h)) for h in (4, 8)]
    out += [("string 48 el., A/L 0.004", h, 16,
             lambda h: cb.backbone(s48, (0.0, 0.004), harmonics=h)) for h in (4, 6)]
    return out


def calibrate(branch: cb.Branch, h_ref: int, every: int = 2) -> dict:
    prob = branch.context["holder"]["problem"]
    cont = make_continuer("palc", None, None, [])
    holder: dict = {}
    rows = []
    for p in branch.points[1::every]:
        if not np.isfinite(p.lam):
            continue
        new, z0, z = more_harmonics(holder, prob, p, h_ref, cont)
        if z is None:
            continue
        true = max(relative_changes(new, z0, z))
        rows.append((true, point_epsilon2(prob, p), estimate_error(holder, prob, p)))
    r = np.array(rows)
    big = r[:, 0] > 1e-10  # above rounding
    out = dict(points=len(rows), true=r[:, 0].max(), eps2=r[:, 1].max(), est=r[:, 2].max())
    for j, name in ((1, "eps2"), (2, "est")):
        q = r[big, 0] / r[big, j]
        out[name + "_ratio"] = (q.min(), q.max()) if q.size else (np.nan, np.nan)
    return out


def main(quick: bool = False) -> list[str]:
    lines = ["true error / estimate over the points of fixed-H branches (true error: distance",
             "to the branch converged in H, relative; points with a true error > 1e-10)", "",
             f"{'case':26s}{'H':>3}{'pts':>5}{'max true':>10}{'max eps2':>10}{'max est.':>10}"
             f"{'true/eps2 min..max':>22}{'true/est. min..max':>20}"]
    with threadpool_limits(1):
        for name, h, h_ref, make in cases(quick):
            c = calibrate(make(h), h_ref)
            lines.append(f"{name:26s}{h:>3}{c['points']:>5}{c['true']:>10.2e}{c['eps2']:>10.2e}"
                         f"{c['est']:>10.2e}{c['eps2_ratio'][0]:>11.2f} .. "
                         f"{c['eps2_ratio'][1]:<7.2f}{c['est_ratio'][0]:>9.2f} .. "
                         f"{c['est_ratio'][1]:<7.2f}")
            print(lines[-1], flush=True)
    OUT.mkdir(exist_ok=True)
    (OUT / ("calibration_quick.txt" if quick else "calibration.txt")).write_text(
        "\n".join(lines) + "\n")
    return lines


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    main(parser.parse_args().quick)
