"""``contband modes``: the table of linear natural frequencies of a model."""

from __future__ import annotations

import sys

import numpy as np

from contband._core.resources import require_memory
from contband.cli._common import (
    add_model_arguments,
    add_output_arguments,
    build_model,
    check_paths,
    positive_int,
)
from contband.systems.fluid.band import BandInAir
from contband.systems.linear import check_n_modes


def register(sub) -> None:
    """Add the ``modes`` command."""
    m = sub.add_parser("modes", help="table of linear natural frequencies",
                       description="Linear natural frequencies and damping ratios of a model "
                                   "(for band: coupled with the air).")
    add_model_arguments(m)
    m.add_argument("--n-modes", type=positive_int, default=None, metavar="N",
                   help=f"number of modes, at most the model's DOFs (as linear_modes' "
                        f"n_modes; default: {DEFAULT_TABLE_MODES}, or the DOFs if fewer)")
    m.add_argument("--no-complex", action="store_true",
                   help="band: skip the true complex eigenvalue of the damped coupled problem")
    add_output_arguments(m, "the table")
    m.set_defaults(run=run)


#: Modes of the table without ``--n-modes`` (fewer for a model with fewer DOFs).
DEFAULT_TABLE_MODES = 4
#: Damping ratios and decay rates below this are the eigensolvers' round-off (printed as 0).
ROUND_OFF = 1e-10


def _clean(value: float) -> float:
    return 0.0 if abs(value) < ROUND_OFF else value


def run(args) -> int:
    """Linear frequencies, vacuum (QEP) or coupled with the air."""
    from contband.systems.fluid.linear_air import complex_eigenvalue, linear_frequency

    model = build_model(args.model, args.set)
    check_paths(args)
    args.n_modes = check_n_modes(args.n_modes, model, DEFAULT_TABLE_MODES, "--n-modes")
    need, detail = model.analysis_memory(1)
    require_memory(need, f"the linear modes of model '{args.model}' ({detail})")
    scale = model.frequency_scale()
    in_air = isinstance(model, BandInAir)
    want_complex = in_air and not args.no_complex
    rows, notes = [], []
    if hasattr(model, "grid_scale_fraction") or in_air:
        # strings: each mode identified physically (critical speed, supercritical
        # tracking, grid-scale FE modes); a mode without a real frequency gets a note
        from contband._core.errors import NoSolutionError

        for n in range(1, args.n_modes + 1):
            try:
                f, zeta, phi = linear_frequency(model, n)
            except NoSolutionError as exc:
                notes.append(f"mode {n}: {exc}")
                rows.append((n, np.nan, np.nan, np.nan, complex(np.nan, np.nan)))
                continue
            lam = complex(np.nan, np.nan)
            if want_complex:
                om, xi, ph = model.coupled_linear_mode(n)
                lam, _ = complex_eigenvalue(model, n, start=(om, xi, ph))
            rows.append((n, f * scale, f, zeta, lam))
        if all(np.isnan(r[1]) for r in rows):
            raise NoSolutionError(notes[0].split(": ", 1)[1])
    else:
        import warnings

        from contband.systems.linear import ComplexFrequencyWarning, linear_modes
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ComplexFrequencyWarning)
            lm = linear_modes(model, args.n_modes)
        for n, lam in enumerate(lm.eigenvalues, start=1):
            rows.append((n, lam.imag, lam.imag / scale, -lam.real / abs(lam),
                         complex(np.nan, np.nan)))
        if lm.unstable.size:
            notes.append(f"{lm.unstable.size} unstable (divergence/flutter) eigenvalue(s) "
                         "excluded")
    head = f"{'mode':>4} {'omega [rad/s]':>14} {'F':>10} {'zeta':>10}"
    if want_complex:
        head += f" {'Re lam/w_l0':>12} {'Im lam/w_l0':>12} {'zeta_true':>10}"
    kind = "EPMC xi/(2 omega)" if in_air else "-Re lam/|lam|"
    lines = [f"linear modes of '{args.model}' (F = omega/{scale:.6g} rad/s; zeta: {kind})",
             head]
    for n, om, f, zeta, lam in rows:
        if np.isnan(om):
            lines.append(f"{n:4d} {'none':>14} (no periodic linear mode; see the note)")
            continue
        line = f"{n:4d} {om:14.6f} {f:10.6f} {_clean(zeta):10.3e}"
        if want_complex:
            line += (f" {_clean(lam.real / scale):12.4e} {lam.imag / scale:12.6f}"
                     f" {_clean(-lam.real / abs(lam)):10.3e}")
        lines.append(line)
    print("\n".join(lines))
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.out:
        from contband.io.archive import write_modes

        write_modes(args.out, {
            "mode": np.array([r[0] for r in rows]),
            "omega": np.array([r[1] for r in rows]),
            "F": np.array([r[2] for r in rows]),
            "damping_ratio": np.array([r[3] for r in rows]),
            "eigenvalue": np.array([r[4] for r in rows], dtype=complex),
        }, model=args.model, frequency_scale=scale, parameters=dict(model.p))
        print(f"wrote {args.out}")
    return 0
