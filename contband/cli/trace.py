"""``contband backbone|response|sweep MODEL``: trace one branch and print its table.

Every option and combination is checked before the run (:func:`plan`). A run shows one
progress line per continuation point on stderr and ends with a summary table on stdout.
What depends on the result (``--switch-at BP1`` on a branch without a branch point,
``--fold-in`` on a response without a fold) fails after ``--out`` and ``--plot`` have
been written with what was computed. Ctrl-C (or SIGTERM) stops the run and still writes
every finished point (exit code 130).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import dataclass, field

from contband import quantities
from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.cli._common import (
    MAX_HARMONICS,
    MODELS,
    add_accuracy_arguments,
    add_model_arguments,
    add_output_arguments,
    budget_kwargs,
    build_model,
    check_accuracy_options,
    check_mode,
    check_paths,
    check_run_size,
    finite_float,
    harmonic_span,
    max_points,
    on_interrupt,
    parse_h_range,
    parse_harmonics,
    parse_range,
    positive_int,
    progress_line,
    refuse_unused,
    register_actions,
    stopped,
    summary,
)
from contband.systems._base import System


def _common_options() -> argparse.ArgumentParser:
    """Options shared by ``backbone``, ``response`` and ``sweep``."""
    common = argparse.ArgumentParser(add_help=False)
    register_actions(common)
    add_model_arguments(common)
    common.add_argument("--harmonics", default="auto",
                        help="'auto' (adapted within --h-range to meet --tol) or a fixed "
                             f"number 1..{MAX_HARMONICS} (without --tol a fixed count only "
                             "reports its error estimate)")
    add_accuracy_arguments(common)
    common.add_argument("--h-range", default="4:32", metavar="HMIN:HMAX",
                        help="range of the adaptive harmonic count")
    common.add_argument("--max-points", type=max_points, default=None, metavar="N",
                        help="points of the branch, the first and the located special points "
                             "included (default: 400 for backbone and sweep, 1000 for "
                             "response)")
    add_output_arguments(common, "every branch of the run")
    common.add_argument("--plot", default=None, metavar="FILE.png",
                        help="write a plot (.png, .pdf or .svg; checked before the run)")
    common.add_argument("--quiet", action="store_true", help="no progress lines")
    common.add_argument("--stability", action="store_true",
                        help="Floquet stability (Hill) at every point: a 'stable' column, "
                             "dashed unstable parts; detect PD and NS")
    common.add_argument("--switch-at", default=None, metavar="LABEL",
                        help="then follow the other branch at a special point: BP1, BP2, ... "
                             "(branch point) or PD1, ... (period doubling, needs --stability)")
    return common


def register(sub) -> None:
    """Add the ``backbone``, ``response`` and ``sweep`` commands."""
    common = _common_options()
    b = sub.add_parser("backbone", parents=[common], help="free vibration: frequency vs amplitude",
                       description="Backbone curve: free periodic vibration continued in "
                                   "amplitude from a linear mode.")
    b.add_argument("--amplitude", default=None, metavar="A0:A1",
                   help="non-dimensional amplitude range: A/L for string and band (default "
                        "0:0.01), max|x| in m for duffing (default 0.01:2); A0 = 0 starts "
                        "from the exact linear limit")
    b.add_argument("--mode", type=positive_int, default=1,
                   help="linear mode number (1 = fundamental)")
    b.add_argument("--start", default="linear",
                   choices=("linear", "rotating-wave", "air-density"),
                   help="where the branch starts: the linear mode, or above the critical "
                        "speed at finite amplitude (the middle of --amplitude): the "
                        "rotating-wave estimate or the air-density homotopy from vacuum "
                        "(docs/supercritical.md)")
    b.add_argument("--resonance", default="end", choices=("end", "follow"),
                   help="at a fold in amplitude caused by an internal resonance: end the "
                        "branch there with the reason (harmonic and mode), or follow it "
                        "with the harmonics it needs")
    r = sub.add_parser("response", parents=[common], help="forced response vs frequency",
                       description="Forced response continued in the excitation frequency "
                                   "(needs --set force=...).")
    r.add_argument("--frequency", default=None, metavar="F0:F1",
                   help="frequency range, from F0 to F1 (F1 < F0 runs downwards): F = "
                        "omega/omega_l0 for string and band (default 0.6:1.0 and 0.2:0.3), "
                        "omega in rad/s for duffing (default 0.5:2.5)")
    r.add_argument("--fold-in", default=None, metavar="PARAMETER",
                   help="then continue a fold of the response in this continuable parameter "
                        "(e.g. force); needs --fold-values")
    r.add_argument("--fold-values", default=None, metavar="P0:P1",
                   help="parameter range of the fold curve; must contain the model's value")
    r.add_argument("--fold-at", default=None, metavar="LABEL",
                   help="which fold to continue: LP1, LP2, ... (default LP1)")
    s = sub.add_parser("sweep", parents=[common],
                       help="continuation in a parameter at fixed amplitude or frequency",
                       description="Continuation in a model parameter, at a fixed amplitude "
                                   "(free vibration) or a fixed frequency (forced).")
    s.add_argument("--parameter", required=True,
                   help="continuable parameter, e.g. velocity ('contband params MODEL')")
    s.add_argument("--values", required=True, metavar="P0:P1",
                   help="parameter range, from P0 to P1")
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--amplitude", type=finite_float, metavar="A",
                   help="fixed non-dimensional amplitude (free vibration, [KL09] Fig. 8)")
    g.add_argument("--frequency", type=finite_float, metavar="F",
                   help="fixed frequency, F for string and band, omega for duffing (forced)")
    g.add_argument("--free-frequency", type=finite_float, metavar="F",
                   help="free vibration at this fixed frequency (F, or omega for duffing): "
                        "amplitude against the parameter ([KL09] Fig. 7)")
    s.add_argument("--amplitude-max", type=finite_float, default=None, metavar="A",
                   help="with --free-frequency: top of the amplitude window (default: the "
                        "end of the model's default backbone range, 0.01 for string/band)")
    s.add_argument("--mode", type=positive_int, default=None,
                   help="linear mode number (with --amplitude; default 1)")
    for p in (b, r, s):
        p.set_defaults(run=run)


@dataclass
class Plan:
    """Everything a run needs, checked before it starts."""

    model: System
    kwargs: dict
    switch: tuple[str, int] | None = None
    fold: dict | None = None
    extra: dict = field(default_factory=dict)


def plan(args) -> Plan:
    """Check every option and combination of ``args``; raise ParameterError (or a subclass)."""
    model = build_model(args.model, args.set)
    defaults = MODELS[args.model][1]
    check_paths(args)
    check_accuracy_options(args)
    check_mode(getattr(args, "mode", None), model)
    kw = {"h_range": parse_h_range(args.h_range), "eps2": args.eps2, "tol": args.tol,
          "progress": None if args.quiet else progress_line, "stability": args.stability,
          **budget_kwargs(args)}
    if args.h_max is not None and args.h_max < kw["h_range"][0]:
        raise ParameterError(f"--h-max must be >= HMIN = {kw['h_range'][0]} of --h-range, "
                             f"got {args.h_max}")
    if args.max_points is not None:
        kw["max_points"] = args.max_points
    kw["harmonics"] = parse_harmonics(args.harmonics)
    if kw["harmonics"] != "auto":  # a fixed count has no range (--h-range is refused)
        kw["h_range"] = None
    out = Plan(model, kw)
    if args.command == "backbone":
        start = args.start.replace("-", "_")
        kw["amplitude"] = parse_range(args.amplitude or defaults["amplitude"], "amplitude")
        kw["mode"] = args.mode
        kw["resonance"] = args.resonance
        if start != "linear":
            kw["start"] = start
            refuse_unused(args, f"with --start {args.start} (the supercritical start "
                          "traces its branch without stability or events; "
                          "docs/supercritical.md)", "stability", "switch_at")
    elif args.command == "response":
        if not model.excitation():
            raise ParameterError(f"model '{args.model}' has no excitation; set force != 0 "
                                 "(--set force=...)")
        f0, f1 = parse_range(args.frequency or defaults["frequency"], "frequency")
        if min(f0, f1) <= 0:
            raise ParameterError(f"--frequency must be positive, got {f0:g}:{f1:g}")
        scale = model.frequency_scale()
        kw["frequency"] = (f0 * scale, f1 * scale)
        out.fold = _fold_plan(args, model)
    else:
        model.require_continuable(args.parameter)
        par = model.parameter(args.parameter)
        values = parse_range(args.values, "values")
        kw["values"] = tuple(par.validate(v) for v in values)
        if args.amplitude_max is not None and args.free_frequency is None:
            raise ParameterError("--amplitude-max applies to --free-frequency only")
        if args.free_frequency is not None:
            if args.free_frequency <= 0:
                raise ParameterError(f"--free-frequency must be > 0, got "
                                     f"{args.free_frequency:g}")
            a_max = args.amplitude_max
            if a_max is None:
                a_max = parse_range(defaults["amplitude"], "amplitude")[1]
            elif a_max <= 0:
                raise ParameterError(f"--amplitude-max must be > 0, got {a_max:g}")
            kw.update(frequency=args.free_frequency * model.frequency_scale(), free=True,
                      amplitude_max=a_max)
        elif args.frequency is not None:
            if args.frequency <= 0:
                raise ParameterError(f"--frequency must be > 0, got {args.frequency:g}")
            if not model.with_params(**{args.parameter: values[0]}).excitation():
                raise ParameterError(f"--frequency: model '{args.model}' has no excitation "
                                     f"at {args.parameter} = {values[0]:g}; set force != 0")
            kw["frequency"] = args.frequency * model.frequency_scale()
        elif args.amplitude <= 0:
            raise ParameterError(f"--amplitude must be > 0, got {args.amplitude:g}")
        else:
            kw["amplitude"] = args.amplitude
        if args.frequency is not None:
            refuse_unused(args, "with --frequency (a forced sweep starts from the forced "
                          "solution; the linear mode starts one at a fixed --amplitude or "
                          "--free-frequency)", "mode")
        else:
            kw["mode"] = args.mode or 1
    if args.switch_at:
        out.switch = _switch_label(args.switch_at)
        if out.switch[0] == "PD" and not args.stability:
            raise ParameterError(f"--switch-at {args.switch_at}: period doubling is detected "
                                 "only with --stability")
    _check_size(args, model, kw, out)
    return out


def _check_size(args, model: System, kw: dict, p: Plan) -> None:
    """Memory of the branches (and room for the archive) before the run."""
    from contband.analyses._common import defaults as analysis_defaults

    name = "parameter" if args.command == "sweep" else args.command
    points = kw.get("max_points") or analysis_defaults(name).step.max_points
    h0, h1 = harmonic_span(kw["harmonics"], kw["h_range"])
    n = 1 + (p.switch is not None) + (p.fold is not None)
    check_run_size(model, h0, h1, points, n, out=args.out, stability=args.stability,
                   what="the branch" if n == 1 else f"the {n} branches")


def _fold_plan(args, model: System) -> dict | None:
    if args.fold_in is None:
        if args.fold_values is not None:
            raise ParameterError("--fold-values needs --fold-in PARAMETER")
        if args.fold_at is not None:
            raise ParameterError("--fold-at needs --fold-in PARAMETER (and --fold-values)")
        return None
    args.fold_at = args.fold_at or "LP1"
    if args.fold_values is None:
        raise ParameterError("--fold-in needs --fold-values P0:P1")
    model.require_continuable(args.fold_in)
    par = model.parameter(args.fold_in)
    lo, hi = sorted(par.validate(v) for v in parse_range(args.fold_values, "fold-values"))
    value = float(model.p[args.fold_in])
    if not lo <= value <= hi:
        raise ParameterError(f"--fold-values {args.fold_values} must contain the model's "
                             f"{args.fold_in} = {value:g} (the fold curve starts there)")
    if not re.fullmatch(r"LP[1-9]\d*", args.fold_at.upper()):
        raise ParameterError(f"--fold-at must be LP<n> with n >= 1, got {args.fold_at!r}")
    return {"parameter": args.fold_in, "bounds": (lo, hi), "at": args.fold_at.upper()}


def _switch_label(text: str) -> tuple[str, int]:
    """``"BP2"`` -> ``("BP", 2)``; only BP and PD points can be switched at."""
    m = re.fullmatch(r"(BP|PD)([1-9]\d*)?", text.upper())
    if m is None:
        raise ParameterError(f"--switch-at must be BP<n> or PD<n> with n >= 1, got {text!r}")
    return m.group(1), int(m.group(2) or 1)


def _trace(args, p: Plan, writer=None):
    """Compute the branch; ``writer`` (an archive) records the call and every point."""
    from contband.analyses.backbone import backbone
    from contband.analyses.response import forced_response
    from contband.analyses.sweep import parameter_continuation

    kw = dict(p.kwargs)
    if args.command == "backbone":
        call = (backbone, {"system": p.model, **kw})
    elif args.command == "response":
        call = (forced_response, {"system": p.model, **kw})
    else:
        call = (parameter_continuation, {"system": p.model, "name": args.parameter, **kw})
    if writer is not None:
        call[1]["sink"] = writer
        writer.expect(*call)  # what `contband resume` computes again
    return call[0](**call[1])


def _labels_text(branch) -> str:
    have = sorted({pt.label for _, pt in branch.special()})
    return ", ".join(have) or "none"


def run(args) -> int:
    """Trace the branch of ``args.command`` and write what was asked for."""
    p = plan(args)
    if not args.out:
        on_interrupt(lambda: "nothing was kept (no --out)")
        return _run(args, p, None)
    from contband.io.archive import ArchiveWriter

    # checked and locked before computing; every point is streamed to it
    with ArchiveWriter(args.out, force=args.force) as writer:
        on_interrupt(lambda: kept_in(writer))
        return _run(args, p, writer)


def kept_in(writer) -> str:
    """``run.h5 keeps N points ...; continue with: contband resume run.h5``."""
    from contband.io.archive import journal_path

    n = sum(len(b.points) for b in writer.state.branches.values())
    n += sum(len(b.points) for s in writer.state.surfaces.values()
             for b in s.branches.values())
    tasks = [t for s in writer.state.surfaces.values() for t in s.tasks]
    done = sum(t["status"] == "done" for t in tasks)
    what = f"{n} finished point(s)" + (f", {done} of {len(tasks)} task(s) done" if tasks
                                       else "")
    if not writer.written:
        return f"nothing was finished; {writer.path} is unchanged"
    where = writer.path if not journal_path(writer.path).exists() else (
        f"{writer.path} (with its journal)")
    return f"{where} keeps {what}; continue with: contband resume {writer.path}"


def _run(args, p: Plan, writer) -> int:
    """Compute, print and write (``writer`` is the archive or None)."""
    t0 = time.perf_counter()
    branch = _trace(args, p, writer)
    print(summary(branch, time.perf_counter() - t0))
    hint = continue_hint(branch, getattr(args, "argv", None) or sys.argv[1:])
    if hint:
        print(hint)
    branches, fold_curve = [branch], None
    late_error: ParameterError | None = None
    interrupted = branch.status is Status.STOPPED_BY_USER
    if p.switch is not None and not interrupted:
        label, number = p.switch
        found = branch.special(label)
        if len(found) < number:
            late_error = ParameterError(
                f"--switch-at {label}{number}: branch '{branch.name}' has {len(found)} point(s) "
                f"labelled {label} (labels: {_labels_text(branch)})")
        else:
            from contband.analyses.switching import period_doubled_branch, switch_branch

            index = found[number - 1][0]
            t1 = time.perf_counter()
            follow = switch_branch if label == "BP" else period_doubled_branch
            other = follow(branch, index, max_points=args.max_points)
            print(summary(other, time.perf_counter() - t1))
            branches.append(other)
            interrupted = other.status is Status.STOPPED_BY_USER
    if p.fold is not None and not interrupted and late_error is None:
        number = int(p.fold["at"][2:])
        if len(branch.special("LP")) < number:
            late_error = ParameterError(
                f"--fold-at {p.fold['at']}: the response has {len(branch.special('LP'))} "
                f"fold(s) (labels: {_labels_text(branch)}); no fold curve")
        else:
            from contband.analyses.fold import fold_continuation

            t1 = time.perf_counter()
            fold_curve = fold_continuation(branch, p.fold["parameter"], p.fold["bounds"],
                                           at=p.fold["at"], max_points=args.max_points,
                                           progress=None if args.quiet else progress_line,
                                           harmonics=p.kwargs["harmonics"], tol=args.tol,
                                           eps2=args.eps2, h_range=p.kwargs["h_range"],
                                           **budget_kwargs(args))
            print(summary(fold_curve, time.perf_counter() - t1))
            branches.append(fold_curve)
            interrupted = fold_curve.status is Status.STOPPED_BY_USER
    _write(args, branches, fold_curve, writer)
    if late_error is not None:
        raise late_error
    if interrupted:
        n = sum(len(b) for b in branches)
        return stopped(kept_in(writer) if writer is not None else
                       f"the {n} finished point(s) are in the table above (no --out)")
    return 0 if all(b.status.conclusive for b in branches) else 1


def continue_hint(branch, argv) -> str:
    """The command that goes on where ``branch`` ended early with a reason, or ``""``.

    ``argv`` is the command line without the program name; the option that lifts the
    limit replaces or extends it.
    """
    from contband._core.status import Status

    add = {Status.INTERNAL_RESONANCE: ["--resonance", "follow"],
           Status.MAX_HARMONICS: ["--h-max", str(_more(branch.settings.get("h_max", 32)))],
           Status.MAX_SECONDS: ["--max-seconds", "<more>"]}.get(branch.status)
    if branch.status is Status.INTERNAL_RESONANCE and branch.settings.get("go_on"):
        add = list(branch.settings["go_on"])  # e.g. a finer mesh: ["--set", "n_elements=24"]
    if add is not None and add[0] == "--h-max" and int(add[1]) <= int(
            branch.settings.get("h_max", 32)):
        return ""  # at MAX_HARMONICS already: no larger budget to offer
    if add is None or not argv:
        return ""
    args = list(argv)
    if add[0] == "--set":  # replace the parameter's value, keep the other --set
        name = add[1].split("=", 1)[0] + "="
        for i in range(len(args) - 1, -1, -1):
            if args[i].startswith(f"--set={name}"):
                del args[i]
            elif args[i] == "--set" and i + 1 < len(args) and args[i + 1].startswith(name):
                del args[i:i + 2]
    elif add[0] in args:  # replace the option's value
        i = args.index(add[0])
        del args[i:i + 2]
    return "to go on: contband " + " ".join(_quote(a) for a in args + add)


def _more(h) -> int:
    h = int(h)
    return min(MAX_HARMONICS, h + max(8, h // 2))


def _quote(text: str) -> str:
    import shlex

    return shlex.quote(text)


def _write(args, branches, fold_curve, writer) -> None:
    if writer is not None:
        writer.close(branches)  # a signal meanwhile waits for the file to be complete
        print(f"wrote {args.out}")
    if args.plot:
        from contband.plotting import save_plot

        main = [b for b in branches if b is not fold_curve]
        settings = branches[0].settings
        par = quantities.continued(settings)
        meta = settings.get("system")
        x, y, fixed = "F", "amplitude", ""
        if args.command == "sweep":
            x, y = "lam", "F" if args.amplitude is not None else "amplitude"
            if args.amplitude is not None:
                key, value = "amplitude", args.amplitude
            else:
                value = (args.free_frequency if args.free_frequency is not None
                         else args.frequency)
                key = "F"
            fixed = f"{quantities.header(key, meta).split('[')[0]} = {value:g}"
        save_plot(main, args.plot, x=x, y=y,
                  title=quantities.title(args.command, meta, par, fixed))
        print(f"wrote {args.plot}")
        if fold_curve is not None:  # where the response jumps: (parameter, F)
            from contband.plotting import figure_beside

            fold_path = figure_beside(args.plot, "fold")
            save_plot([fold_curve], fold_path, x="lam", y="F",
                      title=quantities.title(f"fold curve in {args.fold_in}",
                                             settings.get("system"), args.fold_in))
            print(f"wrote {fold_path}")
