"""The paper's band at V = 0.8 followed beyond its internal-resonance fold (issue 16, item 3).

``contband backbone string --set velocity=0.8 --resonance follow`` in Python: the branch's
points, status, reason and CPU time, the share of the 5th harmonic along it, and the two
smallest singular values of the extended Jacobian :math:`[J_u\\ J_\\lambda]` (relative to
the largest) at some of its points: where they fall to rounding, the branch is singular and
no corrector can follow it (the stall monitor ends it, ``contband.analyses.limits``).

Run from the repository root (about 10 s of CPU, plus 20 s for the singular values)::

    python studies/benchmarks/bench_follow.py [--elements N] [--max-seconds S] [--no-svd]

``--elements`` refines the string (is the singular point a property of the mesh?).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.linalg as sl
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.problems import Backbone
from contband.analyses.resonance import harmonic_shares


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--elements", type=int, default=12)
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--no-svd", action="store_true")
    args = ap.parse_args()
    s = cb.VacuumString(velocity=0.8, n_elements=args.elements)
    s = s.with_params(force=0.0) if "force" in s.p else s  # what backbone() continues
    with threadpool_limits(1):
        c0 = time.process_time()
        br = cb.backbone(s, (0.0, 0.01), resonance="follow", max_seconds=args.max_seconds)
        cpu = time.process_time() - c0
    print(f"V = 0.8, {args.elements} elements, resonance='follow': {len(br)} points, "
          f"{cpu:.1f} s CPU, load {os.getloadavg()[0]:.1f}; status {br.status.name}")
    print(f"reason: {br.settings.get('reason')}")
    print(f"special points: {[(p.label, round(p.data['amplitude'], 7)) for _, p in br.special()]}")
    print(f"resonances: {br.settings.get('resonances')}")
    if args.no_svd:
        return
    print(f"{'point':>5} {'A/L':>10} {'F':>9} {'H':>3} {'X5/X1':>6} {'sigma_min/max':>14} "
          f"{'(next)':>9}")
    n = len(br)
    for i in sorted({n // 3, n // 2, 2 * n // 3, n - 8, n - 3, n - 1}):
        p = br.points[i]
        h = int(p.data["harmonics"])
        hb = cb.HarmonicBalance(s, h)
        prob = Backbone(hb, s.amplitude_dof(), 1.0)
        ju, dl = prob.jacobian(p.u, p.lam)
        ju = ju.toarray() if hasattr(ju, "toarray") else np.asarray(ju)
        sv = sl.svdvals(np.column_stack([ju, dl]))
        x, _, _ = prob.state(p.u, p.lam)
        share = harmonic_shares(hb.coefficients(x), s.dof_scale())[5] if h >= 5 else np.nan
        print(f"{i:>5} {p.data['amplitude']:10.3e} {p.data['F']:9.6f} {h:>3} {share:6.2f} "
              f"{sv[-1] / sv[0]:14.1e} {sv[-2] / sv[0]:9.1e}")


if __name__ == "__main__":
    main()
