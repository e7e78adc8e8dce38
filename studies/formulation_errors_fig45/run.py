"""[KL09] Figs. 4 and 5: frequency error of the condensed/modal models vs the full model.

Every model traces curve AB (V = 0.5, 8 harmonics, force 0.5 N, damping 0.5 N s/m^2, as
``studies/benchmarks/bench_table1.py``). Comparison at exactly the same amplitudes: each
curve locates its crossings of ``N_LEVELS`` amplitude levels (``report_amplitude``, points
labelled ``UA``, located to the continuation's tolerance); the k-th crossing of a level
on one curve is compared with the k-th crossing on the full model's curve, before and
after the folds. The error is 100 (F_model - F_full) / F_full, with no interpolation.

Fig. 4: decomposed, modal (all modes, full projected damping), each with radiation none
and all, and modal (diagonal damping, [KL09] Eq. 23) with radiation all (without
radiation there is no damping to approximate). Fig. 5: modal with truncated mode sets
with and without the static correction (radiation none).

Usage: ``python studies/formulation_errors_fig45/run.py [--level L] [--smoke]`` (level 1,
the paper's 2872 fluid DOFs, is the default; about 10 min), then ``plot.py``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np
from threadpoolctl import threadpool_limits

import contband
from contband.paper.formulations import crossings
from contband.systems.fluid.band import BandInAir

HERE = pathlib.Path(__file__).resolve().parent
BASE = dict(velocity=0.5, force=0.5, damping=0.5)
F_RANGE = (0.22, 0.31)
FIG4 = [("decomposed", {"formulation": "decomposed"}),
        ("modal_full", {"formulation": "modal"}),
        ("modal_diag", {"formulation": "modal", "modal_damping": "diagonal"})]
MODES = (10, 50, 200, 600)


N_LEVELS = 16


def curve(level, f_range, name, amplitudes=(), **p):
    # the paper's mesh layout (2872 DOFs at level 1), as for the documented results
    system = BandInAir(mesh_level=level, fluid_mesh="paper", **BASE, **p)
    w = (f_range[0] * system.omega_l0, f_range[1] * system.omega_l0)
    return contband.forced_response(system, w, harmonics=8, name=name,
                                    report_amplitude=amplitudes)


def error(ref, other, amps):
    """Percent frequency difference at the reference's crossings (NaN where missing)."""
    r, o = crossings(ref, amps), crossings(other, amps)
    return [100.0 * (o[key][1] - f) / f if key in o else float("nan")
            for key, (_, f, _) in r.items()]


def levels(level, f_range, rad):
    """Amplitude levels spanning the curve (from a quick decomposed trace)."""
    probe = curve(level, f_range, "probe", formulation="decomposed", radiation=rad)
    amp = probe.column("amplitude")
    return np.geomspace(1.05 * amp.min(), 0.98 * amp.max(), N_LEVELS)


def run(level=1, f_range=F_RANGE, modes=MODES, fig4=FIG4, radiations=("none", "all"),
        out=None):
    branches, errors = [], {}
    for rad in radiations:
        amps = levels(level, f_range, rad)
        ref = curve(level, f_range, f"full_{rad}", amps, formulation="full", radiation=rad)
        branches.append(ref)
        # without radiation there is no damping matrix to approximate (D = 0): the diagonal
        # modal damping has no effect there and is refused
        models = [(n, p) for n, p in fig4
                  if not (rad == "none" and p.get("modal_damping") == "diagonal")]
        if rad == "none":
            for m in modes:
                for sc in ("yes", "no"):
                    models.append((f"modal_{m}_sc{sc}", {"formulation": "modal", "n_modes": m,
                                                         "static_correction": sc}))
        brs = [curve(level, f_range, f"{n}_{rad}", amps, radiation=rad, **p)
               for n, p in models]
        branches += brs
        errors[rad] = {"amplitude": [a for a, _, _ in crossings(ref, amps).values()]}
        for (n, _), b in zip(models, brs):
            errors[rad][n] = error(ref, b, amps)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        contband.write(out, branches)
        out.with_suffix(".json").write_text(json.dumps(errors, indent=1))
    return branches, errors


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", type=int, default=1)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--out", type=pathlib.Path, default=HERE / "output" / "fig45.h5")
    a = ap.parse_args(argv)
    with threadpool_limits(1):
        if a.smoke:
            _, err = run(0, (0.22, 0.226), modes=(10, 200), fig4=FIG4[:1], radiations=("none",),
                         out=a.out)
        else:
            _, err = run(a.level, out=a.out)
    for rad, d in err.items():
        for k, v in d.items():
            if k != "amplitude":
                print(f"{rad:5s} {k:18s} max |dF/F| = {np.nanmax(np.abs(v)):.3e} % "
                      f"({np.count_nonzero(np.isfinite(v))}/{len(v)} crossings)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
