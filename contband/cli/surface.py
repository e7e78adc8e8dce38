"""``contband surface string|band``: backbones over a velocity grid ([KL09] Figs. 6--8).

One backbone per velocity, stored as one surface; the tables printed at the end are the
per-velocity summary and the exact level sets asked for with ``--frequencies`` (Fig. 7:
A/L against V at fixed F) and ``--amplitudes`` (Fig. 8: F against V at fixed A/L).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from contband._core import interrupts
from contband._core.errors import ParameterError
from contband._core.status import Status
from contband.cli._common import (
    MAX_LEVELS,
    MAX_TASKS,
    add_accuracy_arguments,
    add_model_arguments,
    add_output_arguments,
    budget_kwargs,
    build_model,
    check_accuracy_options,
    check_mode,
    max_points,
    on_interrupt,
    parse_h_range,
    parse_harmonics,
    parse_range,
    positive_int,
    progress_line,
    stopped,
)
from contband.cli._execution import add_execution_arguments, check_tasks, executor_from_args
from contband.cli.trace import kept_in

#: Models with a transport velocity.
SURFACE_MODELS = ("string", "band")
#: The Fig. 8 levels located by default (those below the end of --amplitude).
DEFAULT_AMPLITUDES = "0.0025,0.005,0.0078"


def register(sub) -> None:
    """Add the ``surface`` command."""
    p = sub.add_parser("surface", help="backbones over a velocity grid (amplitude-frequency-"
                                       "velocity surface, Figs. 6-8)")
    add_model_arguments(p)
    p.add_argument("--velocities", required=True, metavar="V0:V1:N",
                   help=f"N velocities from V0 to V1 (or a list V0,V1,...; at most "
                        f"{MAX_TASKS})")
    p.add_argument("--amplitude", default="0:0.01", metavar="A0:A1",
                   help="amplitude range A/L of every backbone (default 0:0.01)")
    p.add_argument("--frequencies", default=None, metavar="F1,F2,...",
                   help="frequencies F located exactly on every backbone (Fig. 7 levels)")
    p.add_argument("--amplitudes", default=None, metavar="A1,A2,...",
                   help="amplitudes A/L in (0, A1] located exactly on every backbone "
                        "(Fig. 8 levels; the end A1 always is; default: those of "
                        f"{DEFAULT_AMPLITUDES} below A1)")
    p.add_argument("--harmonics", default="auto",
                   help="'auto' (adapted within --h-range to meet --tol) or a fixed number")
    add_accuracy_arguments(p)
    p.add_argument("--h-range", default="4:32", metavar="HMIN:HMAX",
                   help="range of the adaptive harmonic count")
    p.add_argument("--mode", type=positive_int, default=1,
                   help="linear mode number (1 = fundamental)")
    p.add_argument("--resonance", default="end", choices=("end", "follow"),
                   help="at a fold in amplitude caused by an internal resonance: end the "
                        "backbone there with the reason, or follow it")
    p.add_argument("--max-points", type=max_points, default=None,
                   help="maximum points per backbone")
    add_output_arguments(p, "the surface: one group of backbones indexed by V, and its index")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="write the backbones (Fig. 6) to FILE.png (.png, .pdf or .svg) and "
                        "beside it FILE_fig7.png (with --frequencies), FILE_fig8.png, "
                        "FILE_surface.png (contours of F over V, A/L), FILE_surface3d.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_execution_arguments(p)
    p.set_defaults(run=run)


def parse_velocities(text: str) -> np.ndarray:
    """``"V0:V1:N"`` (N equally spaced values) or ``"V0,V1,..."``: finite, increasing."""
    rule = (f"--velocities must be V0:V1:N (V0 < V1, 2 <= N <= {MAX_TASKS}) or a list "
            f"V0,V1,... of increasing numbers")
    grid = ":" in text
    try:
        if grid:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            v0, v1, n = float(parts[0]), float(parts[1]), int(parts[2])
        else:
            values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ParameterError(f"{rule}, got {text!r}") from None
    if grid:
        if n == 1:
            raise ParameterError(f"--velocities V0:V1:1 would compute V0 only; give N >= 2 "
                                 f"or the list V0, got {text!r}")
        if not (math.isfinite(v0) and math.isfinite(v1)) or not 2 <= n <= MAX_TASKS \
                or v1 <= v0:
            raise ParameterError(f"{rule}, got {text!r}")
        values = np.linspace(v0, v1, n)
    if not np.all(np.isfinite(values)) or values.size > MAX_TASKS or np.any(
            np.diff(values) <= 0):
        raise ParameterError(f"{rule}, got {text!r}")
    return values


def parse_list(text: str | None, name: str, limit: int = MAX_LEVELS) -> list[float]:
    """``"a,b,c"`` -> finite floats (None: no values)."""
    if text is None:
        return []
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ParameterError(f"--{name} must be numbers separated by commas, got {text!r}") \
            from None
    if not all(math.isfinite(v) for v in values) or len(values) > limit:
        raise ParameterError(f"--{name} must be at most {limit} finite numbers separated by "
                             f"commas, got {text!r}")
    if len(set(values)) != len(values):
        raise ParameterError(f"--{name} lists a value twice: {text!r}")
    return values


def _plan(args):
    """Every option checked before anything runs: ``(model, velocities, ranges, kwargs)``."""
    from contband.analyses.surface import surface_tasks

    if args.model not in SURFACE_MODELS:
        raise ParameterError(f"surface needs a model with a transport velocity: "
                             f"{', '.join(SURFACE_MODELS)}; got {args.model!r}")
    model = build_model(args.model, args.set)
    if any(item.split("=", 1)[0].strip() == "velocity" for item in args.set):
        raise ParameterError("--set velocity cannot be used with surface: --velocities sets "
                             "the velocity of every backbone")
    if args.out:
        from contband.io.archive import check_output

        check_output(args.out, force=args.force)
    check_accuracy_options(args)
    velocities = parse_velocities(args.velocities)
    amplitude = parse_range(args.amplitude, "amplitude")
    frequencies = parse_list(args.frequencies, "frequencies")
    if args.amplitudes is None:
        amplitudes = [a for a in parse_list(DEFAULT_AMPLITUDES, "amplitudes")
                      if a < amplitude[1]]
    else:
        amplitudes = parse_list(args.amplitudes, "amplitudes")
        if any(not 0 < a <= amplitude[1] for a in amplitudes):
            raise ParameterError(f"--amplitudes must lie in (0, {amplitude[1]:g}] (the "
                                 f"--amplitude range), got {args.amplitudes!r}")
        amplitudes = [a for a in amplitudes if a < amplitude[1]]  # A1 is the end point
    h_range = parse_h_range(args.h_range)
    check_mode(args.mode, model)
    harmonics = parse_harmonics(args.harmonics)
    kw = dict(harmonics=harmonics, eps2=args.eps2, tol=args.tol,
              h_range=h_range if harmonics == "auto" else None, resonance=args.resonance,
              **budget_kwargs(args),
              mode=args.mode, progress=None if args.quiet else progress_line)
    if args.h_max is not None and args.h_max < h_range[0]:
        raise ParameterError(f"--h-max must be >= HMIN = {h_range[0]} of --h-range, "
                             f"got {args.h_max}")
    if args.max_points is not None:
        kw["max_points"] = args.max_points
    if args.plot:  # FILE.EXT as for every command; the other figures beside it
        from contband.plotting import check_plot_path

        check_plot_path(args.plot)
    surface_tasks(model, velocities, amplitude, frequencies=frequencies,
                  amplitudes=amplitudes, **kw)  # the API's own checks, before any run
    check_tasks(args, model, kw, len(velocities), "backbone")
    return model, velocities, amplitude, frequencies, amplitudes, kw


def run(args) -> int:
    """Compute the surface, print its tables, write the archive and plots."""
    from contband.analyses.surface import surface
    from contband.io.tasks import surface_runner

    model, velocities, amplitude, frequencies, amplitudes, kw = _plan(args)
    writer = None
    if args.out:
        from contband.io.archive import ArchiveWriter

        writer = ArchiveWriter(args.out, force=args.force)  # checked and locked now
        on_interrupt(lambda: kept_in(writer))
    else:
        on_interrupt(lambda: "nothing was kept (no --out)")
    t0 = time.perf_counter()
    try:
        with executor_from_args(args) as ex:
            runner = surface_runner(writer, "surface", interrupted="return", **ex)
            surf = surface(model, velocities, amplitude, frequencies=frequencies,
                           amplitudes=amplitudes, runner=runner, **kw)
        if writer is not None:
            writer.close()  # the backbones and the index are stored as they end
    except BaseException:
        if writer is not None:
            writer.__exit__(*sys.exc_info())
        raise
    cut = interrupts.received() is not None or any(
        b.status is Status.STOPPED_BY_USER for b in surf.branches)
    print(summary(surf, time.perf_counter() - t0))
    levels = sorted(set(amplitudes) | {amplitude[1]})
    if not cut:
        for line in end_reasons(surf, args):
            print(line)
        for f in frequencies:
            print(level_table(surf.frequency_level(f)))
        for a in levels:
            print(level_table(surf.amplitude_level(a)))
    if writer is not None:
        print(f"wrote {args.out}")
    if args.plot and not cut:
        for path in plots(surf, args.plot, frequencies, levels, args.model):
            print(f"wrote {path}")
    if cut:
        done = sum(b.status is not Status.STOPPED_BY_USER for b in surf.branches)
        return stopped(kept_in(writer) if writer is not None else
                       f"{done} of {len(surf)} backbones are in the table above (no --out)")
    ok = all(b.status.conclusive for b in surf.branches)
    return 0 if ok and any(len(b) for b in surf.branches) else 1


def end_reasons(surf, args) -> list[str]:
    """One line per backbone that ended before its range, with the reason and what to run."""
    from contband.cli.trace import continue_hint

    lines = []
    for v, br in zip(surf.velocities, surf.branches):
        reason = br.settings.get("reason")
        if not reason or len(br) == 0:
            continue
        lines.append(f"V = {v:.4f}: {br.status.name}: {reason}")
        # the single backbone, with the surface's model settings
        sets = [s for s in args.set if s.split("=", 1)[0].strip() != "velocity"]
        argv = ["backbone", args.model, *[f"--set={s}" for s in sets],
                f"--set=velocity={v:.6g}", f"--amplitude={args.amplitude}"]
        if args.harmonics != "auto":
            argv.append(f"--harmonics={args.harmonics}")
        hint = continue_hint(br, argv)
        if hint:
            lines.append(f"  {hint}")
    return lines


def summary(surf, elapsed: float) -> str:
    """One line per velocity: status, points, F at both ends, harmonics, time."""
    lines = [f"surface: {len(surf)} backbones in {elapsed:.2f} s",
             f"{'V':>7} {'points':>6} {'F(A0)':>10} {'F(A1)':>10} {'H max':>5} {'time':>7}  status"]
    for v, br in zip(surf.velocities, surf.branches):
        if len(br) == 0:
            reason = br.settings.get("refusal", br.message)
            lines.append(f"{v:7.4f} {0:6d} {'':>10} {'':>10} {'':>5} {'':>7}  no branch: {reason}")
            continue
        f = br.column("F")
        t = br.points[-1].data.get("elapsed", math.nan)
        if br.status is Status.STOPPED_BY_USER:
            lines.append(f"{v:7.4f} {len(br):6d} {f[0]:10.6f} {f[-1]:10.6f} "
                         f"{int(np.max(br.column('harmonics'))):5d} {t:7.2f}  interrupted "
                         "(contband resume computes it)")
            continue
        lines.append(f"{v:7.4f} {len(br):6d} {f[0]:10.6f} {f[-1]:10.6f} "
                     f"{int(np.max(br.column('harmonics'))):5d} {t:7.2f}  {br.status.name}"
                     f"{_within(br)}")
    return "\n".join(lines)


def _within(br) -> str:
    """``""`` when every point met the tolerance, else how many missed it."""
    acc = br.settings.get("accuracy", {})
    if not acc.get("checked", False):
        return "  (no tolerance)"
    flagged = acc.get("flagged", [])
    return f"  ({len(flagged)} points miss the tolerance)" if flagged else ""


def level_table(level) -> str:
    """The crossings of one level set, per velocity."""
    name = "F" if level.key == "F" else "A/L"
    other = "A/L" if level.key == "F" else "F"
    lines = [f"level {name} = {level.value:g}: {other} against V "
             f"({int(level.exact.sum())} exact, {int((~level.exact).sum())} interpolated)"]
    if not level.velocity.size:
        lines.append("  (no backbone crosses this level)")
    for v, r, o, ex in zip(level.velocity, level.result, level.order, level.exact):
        lines.append(f"  V = {v:7.4f}  {other} = {r:.8g}{'' if ex else '  (interpolated)'}"
                     f"{f'  crossing {o + 1}' if o else ''}")
    return "\n".join(lines)


def plots(surf, path: str, frequencies, amplitudes, model: str) -> list[str]:
    """Fig. 6 to ``path``, Figs. 7-8 and the views beside it; returns the written paths."""
    from contband.plotting import figure_beside as beside
    from contband.plotting import (
        plot_amplitude_levels,
        plot_backbones,
        plot_frequency_levels,
        plot_surface_3d,
        plot_surface_contour,
        save_figure,
    )

    out = []
    ax = plot_backbones(surf, every=max(1, len(surf) // 12))
    ax.set_title(f"backbones of '{model}' (Fig. 6)")
    out.append(save_figure(ax.figure, str(path)))
    if frequencies:
        ax = plot_frequency_levels(surf, frequencies)
        ax.set_title(f"A/L against V at fixed F, '{model}' (Fig. 7)")
        out.append(save_figure(ax.figure, str(beside(path, "fig7"))))
    ax = plot_amplitude_levels([(surf, {"label": model})], amplitudes)
    ax.set_title(f"F against V at fixed A/L, '{model}' (Fig. 8)")
    out.append(save_figure(ax.figure, str(beside(path, "fig8"))))
    if len(surf) > 1:
        ax = plot_surface_contour(surf)
        ax.set_title(f"F over (V, A/L), '{model}'")
        out.append(save_figure(ax.figure, str(beside(path, "surface"))))
    ax = plot_surface_3d(surf)
    out.append(save_figure(ax.figure, str(beside(path, "surface3d"))))
    return out
