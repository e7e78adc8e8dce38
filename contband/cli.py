"""Command line: ``contband backbone|response|sweep|modes MODEL [options]``.

Errors in the input (unknown model or parameter, value out of range, malformed range)
print one line ``contband: error: ...`` naming the allowed values and exit with code 2.
A run shows one progress line per continuation point on stderr and ends with a summary
table on stdout; Ctrl-C (or SIGTERM) stops it and still writes every finished point.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time

import numpy as np

from contband._core.errors import ContbandError, ParameterError
from contband.systems._base import System
from contband.systems.coupled_duffing import CoupledDuffing
from contband.systems.duffing import Duffing
from contband.systems.fluid.band import BandInAir
from contband.systems.string.vacuum import VacuumString

#: Models by CLI name, with the default amplitude and frequency ranges of each.
MODELS: dict[str, tuple[type[System], dict[str, str]]] = {
    "duffing": (Duffing, {"amplitude": "0.01:2", "frequency": "0.5:2.5"}),
    "string": (VacuumString, {"amplitude": "0:0.01", "frequency": "0.6:1.0"}),
    "band": (BandInAir, {"amplitude": "0:0.01", "frequency": "0.2:0.3"}),
    "coupled_duffing": (CoupledDuffing, {"amplitude": "0.01:2", "frequency": "0.8:2.0"}),
}

log = logging.getLogger("contband")


def _range(text: str, name: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise ParameterError(f"--{name} must be START:END, got {text!r}")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--{name} must be two numbers START:END, got {text!r}") from None


def _settings(pairs: list[str]) -> dict[str, str]:
    out = {}
    for item in pairs:
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def build_model(name: str, pairs: list[str]) -> System:
    """The model called ``name`` with ``--set`` values applied (validated)."""
    if name not in MODELS:
        raise ParameterError(f"unknown model {name!r}; valid models: {', '.join(MODELS)}")
    cls = MODELS[name][0]
    values = _settings(pairs)
    known = {p.name: p for p in cls.parameters}
    unknown = sorted(set(values) - set(known))
    if unknown:
        ranges = "; ".join(p.describe_range() for p in cls.parameters)
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)} for model '{name}'. "
                             f"Valid: {ranges}")
    return cls(**values)


def _harmonics(text: str):
    if text == "auto":
        return "auto"
    try:
        n = int(text)
    except ValueError:
        raise ParameterError(f"--harmonics must be 'auto' or an integer in 1..64, got {text!r}") \
            from None
    if not 1 <= n <= 64:
        raise ParameterError(f"--harmonics must be 'auto' or an integer in 1..64, got {n}")
    return n


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="contband",
        description="Backbones, forced responses and parameter sweeps by harmonic balance.")
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("model", nargs="?", default="string",
                        help=f"model: {', '.join(MODELS)} (default: string)")
    common.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="set a model parameter (repeatable)")
    common.add_argument("--harmonics", default=None,
                        help="'auto' (eps2-adaptive within --h-range) or a fixed number; "
                             "default: auto (backbone, sweep), 7 (response)")
    common.add_argument("--eps2", type=float, default=None,
                        help="tolerance of the truncation estimate eps2 (default 0.1)")
    common.add_argument("--h-range", default="4:32", help="adaptive harmonic range (4:32)")
    common.add_argument("--max-points", type=int, default=None, help="maximum branch points")
    common.add_argument("--out", default=None, help="write the branch to this HDF5 file")
    common.add_argument("--plot", default=None, help="write a PNG plot")
    common.add_argument("--quiet", action="store_true", help="no progress lines")
    common.add_argument("--stability", action="store_true",
                        help="Floquet stability (Hill) at every point; detect PD and NS")
    common.add_argument("--switch-at", default=None, metavar="LABEL",
                        help="then follow the other branch at a special point: BP1, BP2, ... "
                             "(branch point) or PD1, ... (period doubling)")
    b = sub.add_parser("backbone", parents=[common], help="free vibration: frequency vs amplitude")
    b.add_argument("--amplitude", default=None, metavar="A0:A1",
                   help="non-dimensional amplitude range (A/L for strings)")
    b.add_argument("--mode", type=int, default=1, help="linear mode number (1 = fundamental)")
    b.add_argument("--start", default="linear",
                   choices=("linear", "rotating-wave", "air-density"),
                   help="where the branch starts: the linear mode (default), or above the "
                        "critical speed at finite amplitude (the middle of --amplitude): the "
                        "rotating-wave estimate or the air-density homotopy from vacuum "
                        "(fixed --harmonics, default 8; docs/supercritical.md)")
    r = sub.add_parser("response", parents=[common], help="forced response vs frequency")
    r.add_argument("--fold-in", default=None, metavar="PARAMETER",
                   help="then continue a fold of the response in this parameter (e.g. force)")
    r.add_argument("--fold-values", default=None, metavar="P0:P1",
                   help="parameter range of the fold curve (with --fold-in)")
    r.add_argument("--fold-at", default="LP1", metavar="LABEL",
                   help="which fold to continue (default LP1)")
    r.add_argument("--frequency", default=None, metavar="F0:F1",
                   help="non-dimensional frequency range (F = omega/omega_l0 for strings, "
                        "omega for duffing)")
    s = sub.add_parser("sweep", parents=[common],
                       help="continuation in a parameter at fixed amplitude or frequency")
    s.add_argument("--parameter", required=True, help="continuable parameter, e.g. velocity")
    s.add_argument("--values", required=True, metavar="P0:P1", help="parameter range")
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--amplitude", type=float, help="fixed non-dimensional amplitude (free)")
    g.add_argument("--frequency", type=float, help="fixed non-dimensional frequency (forced)")
    s.add_argument("--mode", type=int, default=1, help="linear mode number")
    m = sub.add_parser("modes", help="table of linear natural frequencies")
    m.add_argument("model", nargs="?", default="string",
                   help=f"model: {', '.join(MODELS)} (default: string)")
    m.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a model parameter (repeatable)")
    m.add_argument("--n-modes", type=int, default=4, help="number of modes (default 4)")
    m.add_argument("--no-complex", action="store_true",
                   help="band: skip the true complex eigenvalue of the damped coupled problem")
    m.add_argument("--out", default=None, help="write the table to this HDF5 file")
    return p


def _summary(branch, elapsed: float) -> str:
    cols = ["F", "amplitude", "harmonics", "epsilon2"]
    lines = [f"branch '{branch.name}': {len(branch)} points in {elapsed:.2f} s — "
             f"{branch.message}",
             f"{'#':>5} {'label':5} {'F':>11} {'amplitude':>11} {'H':>3} {'eps2':>9}"]
    pts = branch.points
    idx = sorted(set(list(range(0, len(pts), max(1, len(pts) // 10))) + [len(pts) - 1]
                     + [i for i, _ in branch.special()])) if pts else []
    for i in idx:
        d = pts[i].data
        lines.append(f"{i:5d} {pts[i].label:5} {d.get(cols[0], np.nan):11.6f} "
                     f"{d.get(cols[1], np.nan):11.6g} {int(d.get(cols[2], 0)):3d} "
                     f"{d.get(cols[3], np.nan):9.2e}")
    sp = branch.special()
    if sp:
        lines.append("special points: " + ", ".join(
            f"{p.label}@{i} (F={p.data.get('F', np.nan):.6g}, "
            f"A={p.data.get('amplitude', np.nan):.6g})"
            for i, p in sp))
    return "\n".join(lines)


def _sigterm(signum, frame):  # pragma: no cover - exercised by the OS
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``contband`` command."""
    args = _parser().parse_args(argv)
    quiet = getattr(args, "quiet", True)
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO,
                        format="%(message)s", stream=sys.stderr)
    signal.signal(signal.SIGTERM, _sigterm)
    try:
        return _run(args)
    except ContbandError as exc:
        print(f"contband: error: {exc}", file=sys.stderr)
        return 2


def _modes_table(args) -> int:
    """``contband modes``: linear frequencies, vacuum (QEP) or coupled with the air."""
    from contband.analyses.linear_air import complex_eigenvalue, linear_frequency

    model = build_model(args.model, args.set)
    if args.n_modes < 1:
        raise ParameterError(f"--n-modes must be >= 1, got {args.n_modes}")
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
            print(f"note: {lm.unstable.size} unstable (divergence/flutter) eigenvalue(s) "
                  "excluded", file=sys.stderr)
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
        line = f"{n:4d} {om:14.6f} {f:10.6f} {zeta:10.3e}"
        if want_complex:
            line += (f" {lam.real / scale:12.4e} {lam.imag / scale:12.6f}"
                     f" {-lam.real / abs(lam):10.3e}")
        lines.append(line)
    print("\n".join(lines))
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.out:
        import json

        import h5py
        with h5py.File(args.out, "w") as fh:
            g = fh.create_group("modes")
            g["mode"] = np.array([r[0] for r in rows])
            g["omega"] = np.array([r[1] for r in rows])
            g["F"] = np.array([r[2] for r in rows])
            g["damping_ratio"] = np.array([r[3] for r in rows])
            g["eigenvalue"] = np.array([r[4] for r in rows], dtype=complex)
            g.attrs["model"] = args.model
            g.attrs["frequency_scale"] = scale
            g.attrs["parameters"] = json.dumps(dict(model.p), default=str)
        print(f"wrote {args.out}")
    return 0


def _run(args) -> int:
    if args.command == "modes":
        return _modes_table(args)
    from contband.analyses.backbone import backbone
    from contband.analyses.response import forced_response
    from contband.analyses.sweep import parameter_continuation

    model = build_model(args.model, args.set)
    defaults = MODELS[args.model][1]
    h_range = tuple(int(v) for v in _range(args.h_range, "h-range"))
    kw = {"eps2": args.eps2, "h_range": h_range, "progress": None if args.quiet else _progress,
          "stability": args.stability}
    switch = _switch_label(args.switch_at) if args.switch_at else None
    if args.max_points is not None:
        if args.max_points < 1:
            raise ParameterError(f"--max-points must be >= 1, got {args.max_points}")
        kw["max_points"] = args.max_points
    t0 = time.perf_counter()
    if args.command == "backbone":
        start = args.start.replace("-", "_")
        kw["harmonics"] = _harmonics(args.harmonics or ("auto" if start == "linear" else "8"))
        branch = backbone(model, _range(args.amplitude or defaults["amplitude"], "amplitude"),
                          mode=args.mode, start=start, **kw)
    elif args.command == "response":
        kw["harmonics"] = _harmonics(args.harmonics or "7")
        f0, f1 = _range(args.frequency or defaults["frequency"], "frequency")
        scale = model.frequency_scale()
        branch = forced_response(model, (f0 * scale, f1 * scale), **kw)
    else:
        kw["harmonics"] = _harmonics(args.harmonics or "auto")
        freq = None if args.frequency is None else args.frequency * model.frequency_scale()
        branch = parameter_continuation(model, args.parameter,
                                        _range(args.values, "values"), frequency=freq,
                                        amplitude=args.amplitude, mode=args.mode, **kw)
    elapsed = time.perf_counter() - t0
    print(_summary(branch, elapsed))
    branches = [branch]
    if switch is not None:
        from contband.analyses.switching import period_doubled_branch, switch_branch

        label, number = switch
        found = branch.special(label)
        if len(found) < number:
            raise ParameterError(f"--switch-at {label}{number}: the branch has {len(found)} "
                                 f"point(s) labelled {label}")
        index = found[number - 1][0]
        t1 = time.perf_counter()
        if label == "BP":
            other = switch_branch(branch, index, max_points=args.max_points)
        else:
            other = period_doubled_branch(branch, index, max_points=args.max_points)
        print(_summary(other, time.perf_counter() - t1))
        branches.append(other)
    fold_in = getattr(args, "fold_in", None)
    if fold_in:
        from contband.analyses.fold import fold_continuation

        if not args.fold_values:
            raise ParameterError("--fold-in needs --fold-values P0:P1")
        t1 = time.perf_counter()
        curve = fold_continuation(branch, fold_in, _range(args.fold_values, "fold-values"),
                                  at=args.fold_at, max_points=args.max_points,
                                  progress=None if args.quiet else _progress)
        print(_summary(curve, time.perf_counter() - t1))
        branches.append(curve)
    if args.out:
        from contband.io.hdf5 import write
        write(args.out, branches)
        print(f"wrote {args.out}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        from contband.plotting import save_plot
        x = "lam" if args.command == "sweep" else "F"
        save_plot(branches[:1 + (switch is not None)], args.plot, x=x,
                  y="F" if args.command == "sweep" and args.amplitude is not None
                  else "amplitude", title=f"{args.command} {args.model}")
        print(f"wrote {args.plot}")
        if fold_in:  # the fold curve: where the response jumps, in (parameter, F)
            fold_png = str(args.plot).removesuffix(".png") + "_fold.png"
            save_plot(branches[-1:], fold_png, x=fold_in, y="F",
                      title=f"fold of {args.model} in {fold_in}")
            print(f"wrote {fold_png}")
    return 0 if branch.success else 1


def _switch_label(text: str) -> tuple[str, int]:
    """``"BP2"`` -> ``("BP", 2)``; only BP and PD points can be switched at."""
    head, num = text[:2].upper(), text[2:] or "1"
    if head not in ("BP", "PD") or not num.isdigit() or int(num) < 1:
        raise ParameterError(f"--switch-at must be BP<n> or PD<n> with n >= 1, got {text!r}")
    return head, int(num)


def _progress(i, point) -> None:
    d = point.data
    log.info("%5d %-2s F=%.6g A=%.5g H=%d eps2=%.1e newton=%d", i, point.label,
             d.get("F", np.nan), d.get("amplitude", np.nan), d.get("harmonics", 0),
             d.get("epsilon2", np.nan), point.iterations)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
