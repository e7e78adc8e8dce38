"""``contband backbone|response|sweep MODEL``: trace one branch and print its table.

A run shows one progress line per continuation point on stderr and ends with a summary
table on stdout; Ctrl-C (or SIGTERM) stops it and still writes every finished point.
"""

from __future__ import annotations

import argparse
import time

from contband._core.errors import ParameterError
from contband.analyses.backbone import backbone
from contband.analyses.response import forced_response
from contband.analyses.sweep import parameter_continuation
from contband.cli._common import (
    MODELS,
    add_model_arguments,
    build_model,
    parse_harmonics,
    parse_range,
    progress_line,
    summary,
)


def _common_options() -> argparse.ArgumentParser:
    """Options shared by ``backbone``, ``response`` and ``sweep``."""
    common = argparse.ArgumentParser(add_help=False)
    add_model_arguments(common)
    common.add_argument("--harmonics", default=None,
                        help="'auto' (eps2-adaptive within --h-range) or a fixed number; "
                             "default: auto (backbone, sweep), 7 (response)")
    common.add_argument("--eps2", type=float, default=None,
                        help="tolerance of the truncation estimate eps2 (default 0.1)")
    common.add_argument("--h-range", default="4:32", help="adaptive harmonic range (4:32)")
    common.add_argument("--max-points", type=int, default=None, help="maximum branch points")
    common.add_argument("--out", default=None,
                        help="write the branch to this HDF5 archive (.h5), point by point; "
                             "an interrupted run is continued by 'contband resume FILE'")
    common.add_argument("--force", action="store_true",
                        help="overwrite an existing --out file that is not a contband archive")
    common.add_argument("--plot", default=None, help="write a PNG plot")
    common.add_argument("--quiet", action="store_true", help="no progress lines")
    common.add_argument("--stability", action="store_true",
                        help="Floquet stability (Hill) at every point; detect PD and NS")
    common.add_argument("--switch-at", default=None, metavar="LABEL",
                        help="then follow the other branch at a special point: BP1, BP2, ... "
                             "(branch point) or PD1, ... (period doubling)")
    return common


def register(sub) -> None:
    """Add the ``backbone``, ``response`` and ``sweep`` commands."""
    common = _common_options()
    b = sub.add_parser("backbone", parents=[common], help="free vibration: frequency vs amplitude")
    b.add_argument("--amplitude", default=None, metavar="A0:A1",
                   help="non-dimensional amplitude range (A/L for strings)")
    b.add_argument("--mode", type=int, default=1, help="linear mode number (1 = fundamental)")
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
    for p in (b, r, s):
        p.set_defaults(run=run)


def run(args) -> int:
    """Trace the branch of ``args.command`` and write what was asked for."""
    model = build_model(args.model, args.set)
    defaults = MODELS[args.model][1]
    h_range = tuple(int(v) for v in parse_range(args.h_range, "h-range"))
    kw = {"eps2": args.eps2, "h_range": h_range, "progress": None if args.quiet else progress_line,
          "stability": args.stability}
    switch = _switch_label(args.switch_at) if args.switch_at else None
    if args.max_points is not None:
        if args.max_points < 1:
            raise ParameterError(f"--max-points must be >= 1, got {args.max_points}")
        kw["max_points"] = args.max_points
    if not args.out:
        return _run(args, model, defaults, kw, switch, None)
    from contband.io.archive import ArchiveWriter

    # checked and locked before computing; every point is streamed to it
    with ArchiveWriter(args.out, force=args.force) as writer:
        return _run(args, model, defaults, kw, switch, writer)


def _run(args, model, defaults, kw, switch, writer) -> int:
    """Compute, print and write (``writer`` is the archive or None)."""
    if writer is not None:
        kw["sink"] = writer
    t0 = time.perf_counter()
    if args.command == "backbone":
        kw["harmonics"] = parse_harmonics(args.harmonics or "auto")
        call = (backbone, {"system": model, "mode": args.mode, "amplitude": parse_range(
            args.amplitude or defaults["amplitude"], "amplitude"), **kw})
    elif args.command == "response":
        kw["harmonics"] = parse_harmonics(args.harmonics or "7")
        f0, f1 = parse_range(args.frequency or defaults["frequency"], "frequency")
        scale = model.frequency_scale()
        call = (forced_response, {"system": model, "frequency": (f0 * scale, f1 * scale), **kw})
    else:
        kw["harmonics"] = parse_harmonics(args.harmonics or "auto")
        freq = None if args.frequency is None else args.frequency * model.frequency_scale()
        call = (parameter_continuation, {"system": model, "name": args.parameter,
                                         "values": parse_range(args.values, "values"),
                                         "frequency": freq, "amplitude": args.amplitude,
                                         "mode": args.mode, **kw})
    if writer is not None:
        writer.expect(*call)
    branch = call[0](**call[1])
    elapsed = time.perf_counter() - t0
    print(summary(branch, elapsed))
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
        print(summary(other, time.perf_counter() - t1))
        branches.append(other)
    fold_in = getattr(args, "fold_in", None)
    if fold_in:
        from contband.analyses.fold import fold_continuation

        if not args.fold_values:
            raise ParameterError("--fold-in needs --fold-values P0:P1")
        t1 = time.perf_counter()
        curve = fold_continuation(branch, fold_in, parse_range(args.fold_values, "fold-values"),
                                  at=args.fold_at, max_points=args.max_points,
                                  progress=None if args.quiet else progress_line)
        print(summary(curve, time.perf_counter() - t1))
        branches.append(curve)
    if writer is not None:
        writer.close(branches)
        print(f"wrote {args.out}")
    if args.plot:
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
