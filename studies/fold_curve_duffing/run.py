"""Fold curve of the forced Duffing oscillator in the force amplitude: where the response jumps.

x'' + c x' + x + k3 x^3 = F cos(omega t). A forced response at F = force0 gives the
starting fold (LP1); contband.fold_continuation follows the folds in F over
``bounds``, through the cusp (CP, the smallest force with a multivalued response),
with a fixed number of harmonics. For comparison, forced responses at ``check_forces``
are traced independently: their folds must lie on the curve (printed as relative
frequency differences). Writes output/fold_curve.h5 (the fold curve and every
response) and output/fold_curve.png (fold frequency against force; responses in the
frequency--amplitude plane with the projected fold curve).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import contband as cb

OUT = pathlib.Path(__file__).resolve().parent / "output"
SMOKE = dict(c=0.1, k3=1.0, force0=0.2, bounds=(0.02, 0.3), harmonics=5,
             check_forces=(0.1,), frequency=(0.5, 2.5))
FULL = dict(c=0.1, k3=1.0, force0=0.2, bounds=(0.02, 1.0), harmonics=9,
            check_forces=(0.08, 0.15, 0.3, 0.6), frequency=(0.5, 3.5))


def main(c, k3, force0, bounds, harmonics, check_forces, frequency, out=OUT):
    """Trace the fold curve and the check responses; return ``(curve, responses, rows)``."""
    out.mkdir(parents=True, exist_ok=True)
    system = cb.Duffing(c=c, k3=k3, force=force0)
    start = cb.forced_response(system, frequency, harmonics=harmonics, name=f"response_F{force0}")
    t0 = time.perf_counter()
    curve = cb.fold_continuation(start, "force", bounds, report_at=check_forces,
                                 harmonics=harmonics, name="fold_force")
    elapsed = time.perf_counter() - t0
    print(f"fold curve: {len(curve)} points in {elapsed:.2f} s, {curve.message}")
    for _, p in curve.special("CP"):
        print(f"cusp: F = {p.lam:.8f}, omega = {p.u[-1]:.8f}, A = {p.data['amplitude']:.6f}")
    responses, rows = [start], []
    for force in check_forces:
        resp = cb.forced_response(system.with_params(force=force), frequency,
                                  harmonics=harmonics, name=f"response_F{force}")
        responses.append(resp)
        lps = sorted(p.lam for _, p in resp.special("LP"))
        on_curve = sorted(p.u[-1] for _, p in curve.special("UZ") if abs(p.lam - force) < 1e-12)
        for w_lp, w_fold in zip(lps, on_curve):
            rows.append((force, w_lp, w_fold, abs(w_fold / w_lp - 1.0)))
            print(f"F = {force}: response fold omega = {w_lp:.10f}, fold curve "
                  f"{w_fold:.10f}, relative difference {abs(w_fold / w_lp - 1):.1e}")
    cb.write(out / "fold_curve.h5", [curve] + responses)
    plot(curve, responses, out / "fold_curve.png")
    return curve, responses, rows


def plot(curve, responses, path):
    """Fold frequency against force, and the responses with the projected fold curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from contband.plotting import plot_branch

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    plot_branch(curve, x="force", y="frequency", ax=a1)
    for _, p in curve.special("CP"):
        a1.plot(p.lam, p.u[-1], "*", color="tab:red", ms=10)
        a1.annotate("CP", (p.lam, p.u[-1]), textcoords="offset points", xytext=(6, -10))
    a1.set_xlabel("force F")
    a1.set_ylabel("fold frequency omega")
    a1.set_title("fold curve (the response is multivalued inside)")
    for r in responses:
        plot_branch(r, x="frequency", y="amplitude", ax=a2, lw=1)
    a2.plot(curve.column("frequency"), curve.column("amplitude"), "k--", lw=1.5,
            label="fold curve")
    a2.set_xlabel("omega")
    a2.legend(fontsize=8)
    a2.set_title("forced responses and the fold curve")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true")
    args = ap.parse_args()
    main(**(SMOKE if args.smoke else FULL))
