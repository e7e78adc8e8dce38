"""``contband verify`` on the issue's cases: the HB points against the contract, in time.

Cases (docs/theory.md §10): B1, the forced Duffing oscillator (c = 0.1, k3 = 1, F = 0.1,
Omega 0.5 -> 2.5) with H = 7, ``harmonics="auto"`` and H = 1 (which must fail); the
12-element vacuum string at V = 0.5 (backbone to A/L = 0.01, defaults); the modal band,
curve AB of [KL09] Fig. 3 on the paper's fluid mesh (H = 8). Each on the default points.
Then the ratio of the trajectory distance to the true error (shooting) on B1 with
H = 1 ... 3, and the H = 1 error against a converged H = 15 solution.

Usage: ``python run.py [--quick]`` (quick: no band, B1 only on 4 points). Writes
``output/verify.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import contband as cb
from contband.analyses.integration import Orbit

B1 = dict(c=0.1, k3=1.0, force=0.1)


def _summary(v, seconds):
    rows = v.checked
    fin = [r.error for r in rows if np.isfinite(r.error)]
    return {"points": len(v.rows), "checked": len(rows), "met": sum(r.ok for r in rows),
            "max_error": max(fin) if fin else None,
            "max_defect": max(r.defect for r in rows),
            "max_distance": max(r.distance for r in rows),
            "max_frequency_error": max((r.frequency_error for r in rows
                                        if np.isfinite(r.frequency_error)), default=None),
            "seconds": seconds}


def case(name, branch, points=None, out=None):
    t0 = time.perf_counter()
    v = cb.verify(branch, points=points)
    dt = time.perf_counter() - t0
    print(f"== {name} ({dt:.1f} s)")
    print(v, flush=True)
    out[name] = _summary(v, dt)


def _newton(hb, x, omega):
    for _ in range(30):
        ev = hb.evaluate(x, omega, jacobian=True)
        dx = np.linalg.solve(ev.jac_x, ev.residual)
        x = x - dx
        if np.abs(dx).max() < 1e-14 * np.abs(x).max():
            break
    return x


def ratios(out):
    """Trajectory distance / true error, and the error against a converged HB, on B1."""
    res = {}
    for h in (1, 2, 3):
        br = cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics=h)
        v = cb.verify(br, points="0:-1")
        r = [x.distance / x.error for x in v.rows if np.isfinite(x.error) and x.error > 1e-6]
        res[h] = (min(r), max(r))
        print(f"H = {h}: distance / error in {min(r):.2f} .. {max(r):.2f} over {len(r)} points")
    out["distance_over_error"] = res
    br = cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics=1)
    row = cb.verify(br, points="AM").rows[0]
    p = br.points[row.index]
    hb = cb.HarmonicBalance(cb.Duffing(**B1), 15)
    X = hb.coefficients(_newton(hb, cb.HarmonicBalance.pad(p.coefficients.ravel(), 1, 15),
                                p.data["omega"]))
    tau = np.linspace(0, 2 * np.pi, 20001)
    orb = Orbit(p.coefficients, p.data["omega"])
    err = np.abs(orb.at_phase(tau)[0] - Orbit(X, p.data["omega"]).at_phase(tau)[0]).max()
    err /= orb.oscillation([0])
    out["h1_am"] = {"error": row.error, "against_h15": err, "relative": row.error / err - 1}
    print(f"H = 1 at AM: error {row.error:.4e}, against H = 15 {err:.4e} "
          f"(relative {row.error / err - 1:.1e})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    out: dict = {}
    pts = "AM,LP1,0,-1" if args.quick else None
    for h in (7, "auto", 1):
        br = cb.forced_response(cb.Duffing(**B1), (0.5, 2.5), harmonics=h)
        case(f"B1 H={h}", br, pts, out)
    if not args.quick:
        case("string V=0.5", cb.backbone(cb.VacuumString(velocity=0.5), (0.0, 0.01)), None,
             out)
        band = cb.BandInAir(velocity=0.5, force=0.5, damping=0.5, formulation="modal",
                            fluid_mesh="paper")
        w0 = band.omega_l0
        case("band AB modal", cb.forced_response(band, (0.22 * w0, 0.31 * w0), harmonics=8),
             None, out)
        ratios(out)
    print(f"load average {os.getloadavg()[0]:.1f}")
    path = Path(__file__).parent / "output" / "verify.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=float))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
