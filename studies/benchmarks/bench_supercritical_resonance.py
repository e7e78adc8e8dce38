"""The supercritical band in air at V = 1.4 with the defaults (issue 16, item 3).

``contband backbone band --set velocity=1.4 --start rotating-wave`` in Python: the branch is
started from the rotating wave in the middle of the default range and traced both ways with
``harmonics="auto"``. Per leg (towards smaller and larger amplitude): points, branch points,
the harmonic count at the end, the wall time of the leg, the status and the reason; and the
CPU time of the whole run. ``--max-seconds S`` is the time budget per leg (default none);
``--elements N`` the string mesh.

Run from the repository root (minutes of CPU on 12 elements)::

    python studies/benchmarks/bench_supercritical_resonance.py [--max-seconds 300]
"""

from __future__ import annotations

import argparse
import logging
import os
import time

from threadpoolctl import threadpool_limits

import contband as cb


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--elements", type=int, default=12)
    ap.add_argument("--amplitude", default="0:0.01")
    args = ap.parse_args()
    logging.basicConfig(format="%(message)s")
    logging.getLogger("contband").setLevel(logging.INFO)  # each leg's end and reason
    a0, a1 = (float(v) for v in args.amplitude.split(":"))
    band = cb.BandInAir(velocity=1.4, n_elements=args.elements)
    with threadpool_limits(1):
        c0 = time.process_time()
        br = cb.backbone(band, (a0, a1), start="rotating_wave", max_seconds=args.max_seconds)
        cpu = time.process_time() - c0
    print(f"V = 1.4 in air, {args.elements} elements, A/L {a0:g}:{a1:g}: {len(br)} points, "
          f"{cpu:.1f} s CPU, load {os.getloadavg()[0]:.1f}; status {br.status.name}, "
          f"ends {br.settings.get('ends')}")
    legs = {"down": [p for p in br.points if p.s < 0], "up": [p for p in br.points if p.s > 0]}
    for name, pts in legs.items():
        if not pts:
            continue
        end = pts[0] if name == "down" else pts[-1]
        n_bp = sum(p.label == "BP" for p in pts)
        wall = end.data.get("elapsed", 0.0)
        print(f"  {name:>4}: {len(pts)} points, {n_bp} BP, wall {wall:.1f} s, "
              f"end A/L = {end.data['amplitude']:.5f}, F = {end.data['F']:.4f}, "
              f"H = {int(end.data['harmonics'])}")
    print(f"reason: {br.settings.get('reason')}")
    print(f"message: {br.message}")


if __name__ == "__main__":
    main()
