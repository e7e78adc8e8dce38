"""What the default ``harmonics="auto"`` delivers, and what it costs (issue 11).

Three models, one BLAS thread, runs of different variants interleaved so that they see
the same machine load (medians over the repeats):

* **duffing**: conservative Duffing backbone (k = k3 = 1), a = 0.01 ... 10. Maximum relative
  frequency error against the exact elliptic-integral frequency
  (:func:`contband.references.duffing_backbone_frequency`) for the default ``auto`` and
  fixed H = 3 ... 9; the time of ``auto`` against the fixed count with the same error;
* **chain**: the 20-DOF cubic chain (``chain.py``, B3), Omega = 0.12 ... 0.18: the
  amplitude maximum (AM) of mass 1 and both folds (LP) with ``auto``, H = 5, 15 and 21,
  relative to H = 21 (H = 15 and 21 agree to ~1e-7: converged); times;
* **string** (``--string``, about 3 min): the 48-element vacuum string at V = 0.5,
  A/L = 0 ... 0.01, 80 points: the fold and the branch points with ``auto`` and H = 16.

Run from the repository root::

    python studies/benchmarks/bench_accuracy.py                 # duffing + chain (~2 min)
    python studies/benchmarks/bench_accuracy.py --string        # also the string
    python studies/benchmarks/bench_accuracy.py --only string
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

import contband as cb
from contband.references import duffing_backbone_frequency

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from chain import FREQUENCY, Chain  # noqa: E402


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def interleaved(variants: dict, repeats: int) -> tuple[dict, dict]:
    """Run every variant ``repeats`` times in turn; median times and the last results."""
    times = {k: [] for k in variants}
    results = {}
    for _ in range(repeats):
        for k, fn in variants.items():
            results[k], t = timed(fn)
            times[k].append(t)
    return {k: statistics.median(v) for k, v in times.items()}, results


# -- Duffing backbone -------------------------------------------------------------------
def duffing(repeats: int = 15) -> dict:
    system = cb.Duffing(k3=1.0)
    variants = {"auto": lambda: cb.backbone(system, (0.01, 10.0))}
    for h in range(3, 10):
        variants[h] = lambda h=h: cb.backbone(system, (0.01, 10.0), harmonics=h)
    times, res = interleaved(variants, repeats)
    rows = {}
    for k, b in res.items():
        err = np.abs(b.column("frequency") / duffing_backbone_frequency(b.column("amplitude"))
                     - 1.0)
        rows[k] = dict(time=times[k], err=float(err.max()), points=len(b),
                       H=sorted({int(h) for h in b.column("harmonics")}),
                       est=float(np.nanmax(b.column("error_estimate"))))
    auto = rows["auto"]
    # the smallest fixed count at least as accurate as auto (the same error: H = 5 and 6
    # give the same solution for this odd nonlinearity)
    same = min(k for k in rows if k != "auto" and rows[k]["err"] <= auto["err"] * 1.0001)
    return dict(rows=rows, same=same, ratio=auto["time"] / rows[same]["time"])


# -- chain -------------------------------------------------------------------------------
def _features(b) -> dict:
    am = [(p.lam, p.data["amplitude"]) for _, p in b.special("AM")]
    lp = [(p.lam, p.data["amplitude"]) for _, p in b.special("LP")]
    return dict(AM=am, LP=lp)


def chain(repeats: int = 3) -> dict:
    system = Chain()
    variants = {"auto": lambda: cb.forced_response(system, FREQUENCY, harmonics="auto"),
                5: lambda: cb.forced_response(system, FREQUENCY, harmonics=5),
                15: lambda: cb.forced_response(system, FREQUENCY, harmonics=15)}
    times, res = interleaved(variants, repeats)
    (ref, t21) = timed(lambda: cb.forced_response(system, FREQUENCY, harmonics=21))
    times[21], res[21] = t21, ref
    f_ref = _features(ref)
    rows = {}
    for k, b in res.items():
        f = _features(b)
        errs = {}
        for lab in ("AM", "LP"):
            for j, ((w, a), (w0, a0)) in enumerate(zip(f[lab], f_ref[lab])):
                errs[f"{lab}{j + 1} amplitude"] = abs(a / a0 - 1)
                errs[f"{lab}{j + 1} frequency"] = abs(w / w0 - 1)
        rows[k] = dict(time=times[k], points=len(b), features=f, errs=errs,
                       H=(int(b.column("harmonics").min()), int(b.column("harmonics").max())),
                       est=float(np.nanmax(b.column("error_estimate"))),
                       counters=b.settings["counters"], met=b.settings["accuracy"]["met"])
    return rows


# -- string -------------------------------------------------------------------------------
def string(max_points: int = 80) -> dict:
    system = cb.VacuumString(velocity=0.5, n_elements=48)
    rows = {}
    for k in ("auto", 16):
        b, t = timed(lambda k=k: cb.backbone(system, (0.0, 0.01), harmonics=k,
                                            max_points=max_points))
        rows[k] = dict(time=t, points=len(b),
                       special=[(p.label, p.data["amplitude"], p.data["F"])
                                for _, p in b.special() if p.label in ("LP", "BP")],
                       H=(int(b.column("harmonics").min()), int(b.column("harmonics").max())),
                       est=float(np.nanmax(b.column("error_estimate"))),
                       note=b.settings["accuracy"]["note"])
    pairs = []
    ref = rows[16]["special"]
    for lab, a, f in rows["auto"]["special"]:
        cands = [(abs(a2 / a - 1), a2, f2) for lab2, a2, f2 in ref if lab2 == lab]
        if cands:
            d, a2, f2 = min(cands)
            pairs.append((lab, a, a2, d, abs(f / f2 - 1)))
    return dict(rows=rows, pairs=pairs)


def main(which: list[str], quick: bool = False) -> dict:
    out = {}
    load = os.getloadavg()[0]
    with threadpool_limits(1):
        if "duffing" in which:
            out["duffing"] = d = duffing(3 if quick else 15)
            print(f"Duffing backbone a = 0.01..10 (medians of {3 if quick else 15}, load "
                  f"{load:.1f})")
            print(f"  {'harmonics':>9} {'points':>6} {'max rel. freq. error':>21} "
                  f"{'max estimate':>13} {'time [s]':>9}  H used")
            for k, r in d["rows"].items():
                print(f"  {str(k):>9} {r['points']:>6} {r['err']:>21.2e} {r['est']:>13.2e} "
                      f"{r['time']:>9.3f}  {r['H']}")
            print(f"  auto / fixed H = {d['same']} (same error): time ratio {d['ratio']:.2f} "
                  f"(target <= 1.5); auto error {d['rows']['auto']['err']:.2e} "
                  f"(target <= 1e-4)")
        if "chain" in which:
            out["chain"] = rows = chain(1 if quick else 3)
            print(f"\n20-DOF chain, Omega = {FREQUENCY[0]}..{FREQUENCY[1]} (medians of "
                  f"{1 if quick else 3}; H = 21 one run)")
            for k, r in rows.items():
                worst = max(r["errs"].values()) if r["errs"] else np.nan
                feats = ", ".join(f"{lab}{j + 1} ({w:.8f}, {a:.8f})"
                                  for lab in ("AM", "LP") for j, (w, a) in
                                  enumerate(r["features"][lab]))
                print(f"  H={str(k):>4} {r['points']:>4} pts {r['time']:7.2f} s  H in {r['H']} "
                      f"max est {r['est']:.1e}  max rel. diff. to H=21 {worst:.1e}\n"
                      f"         {feats}")
            ra = rows["auto"]
            print(f"  auto: peak and folds within {max(ra['errs'].values()):.1e} of H = 21 "
                  f"(target 1e-3); time auto / H=5 = {ra['time'] / rows[5]['time']:.2f}, "
                  f"auto / H=15 = {ra['time'] / rows[15]['time']:.2f}")
        if "string" in which:
            out["string"] = s = string()
            print("\n48-element string, V = 0.5, A/L = 0..0.01, 80 points")
            for k, r in s["rows"].items():
                sp = ", ".join(f"{lab} {a:.6f}/{f:.5f}" for lab, a, f in r["special"])
                print(f"  H={str(k):>4} {r['points']:>3} pts {r['time']:7.1f} s  H in {r['H']}"
                      f"  {sp}\n         accuracy: {r['note']}")
            for lab, a, a2, d, df in s["pairs"]:
                print(f"  {lab}: auto A/L {a:.6f}, H=16 {a2:.6f}: rel. diff. {d:.1e} in A/L, "
                      f"{df:.1e} in F (target 1 %)")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--string", action="store_true", help="also the 48-element string")
    parser.add_argument("--only", choices=("duffing", "chain", "string"))
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    which = [args.only] if args.only else ["duffing", "chain"] + (["string"] if args.string
                                                                    else [])
    main(which, args.quick)
