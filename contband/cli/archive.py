"""``contband info|plot|resume FILE`` and ``contband batch MODEL``: archives and batches.

* ``info FILE`` -- what an archive holds: branches, points, status, special points,
  settings, surfaces and their tasks, and whether the run is complete, interrupted
  (``contband resume FILE`` continues it) or still being written;
* ``plot FILE [--branch NAME] [--out PNG]`` -- redraw its branches, or one surface as a
  surface (its backbones coloured by the parameter, and contours of F over it);
* ``resume FILE`` -- continue every interrupted branch and surface task;
* ``batch MODEL --parameter P --values P0:P1 --count N`` -- one backbone (or response)
  per parameter value, computed in parallel (``--workers``, ``--executor dask``) and
  stored as a surface of the archive as each finishes.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import numpy as np

from contband._core.errors import ParameterError
from contband.cli._common import (
    MAX_TASKS,
    MODELS,
    add_accuracy_arguments,
    add_model_arguments,
    bounded_int,
    budget_kwargs,
    build_model,
    check_accuracy_options,
    max_points,
    on_interrupt,
    parse_harmonics,
    parse_range,
    progress_line,
    refuse_unused,
    stopped,
    summary,
)
from contband.cli._execution import (
    add_execution_arguments,
    check_execution,
    check_tasks,
    executor_from_args,
)

log = logging.getLogger("contband")


def register(sub) -> None:
    """Add the ``info``, ``plot``, ``resume`` and ``batch`` commands."""
    i = sub.add_parser("info", help="summarise an archive (branches, status, settings)")
    i.add_argument("file", help="archive (.h5)")
    i.add_argument("--settings", action="store_true", help="also print every setting")
    i.set_defaults(run=run_info, quiet=True)
    p = sub.add_parser("plot", help="redraw the branches of an archive")
    p.add_argument("file", help="archive (.h5)")
    p.add_argument("--out", default=None, help="PNG to write (default: FILE with .png)")
    p.add_argument("--branch", default=None, metavar="NAME[,NAME]",
                   help="the branch(es) or the surface to draw (contband info FILE lists "
                        "them; default: every branch with points)")
    p.add_argument("--x", default=None, help="column on the x axis (default by analysis)")
    p.add_argument("--y", default=None, help="column on the y axis (default by analysis)")
    p.set_defaults(run=run_plot, quiet=True)
    r = sub.add_parser("resume", help="continue the interrupted branches of an archive")
    r.add_argument("file", help="archive (.h5) of an interrupted run")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    add_execution_arguments(r)
    r.set_defaults(run=run_resume)
    b = sub.add_parser("batch", help="backbones (or responses) over values of a parameter, "
                                     "in parallel")
    add_model_arguments(b)
    b.add_argument("--parameter", required=True, help="model parameter, e.g. velocity")
    b.add_argument("--values", required=True, metavar="P0:P1", help="parameter range")
    b.add_argument("--count", type=bounded_int(2, MAX_TASKS), default=16,
                   help=f"number of values, P0 and P1 included (default 16, at most "
                        f"{MAX_TASKS})")
    b.add_argument("--analysis", choices=("backbone", "response"), default="backbone")
    b.add_argument("--amplitude", default=None, metavar="A0:A1",
                   help="amplitude range of the backbones")
    b.add_argument("--frequency", default=None, metavar="F0:F1",
                   help="non-dimensional frequency range of the responses")
    b.add_argument("--harmonics", default="auto",
                   help="'auto' (adapted to meet --tol) or a fixed number")
    add_accuracy_arguments(b)
    b.add_argument("--max-points", type=max_points, default=None,
                   help="maximum points per branch")
    b.add_argument("--out", default=None, help="write the surface to this archive (.h5)")
    b.add_argument("--force", action="store_true",
                   help="overwrite an existing --out file that is not a contband archive")
    b.add_argument("--plot", default=None, metavar="FILE.png",
                   help="write a plot of all branches (.png, .pdf or .svg; checked before "
                        "the run)")
    b.add_argument("--quiet", action="store_true", help="no line per finished task")
    add_execution_arguments(b)
    b.set_defaults(run=run_batch)


# -- info -------------------------------------------------------------------------------
def _fmt_params(params: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in sorted(params.items()))


def _branch_lines(name: str, t, indent: str = "") -> list[str]:
    h = t.columns.get("harmonics")
    hs = f", H {int(np.min(h))}..{int(np.max(h))}" if h is not None and len(h) else ""
    status = "interrupted" if t.status == "RUNNING" else t.status
    lines = [f"{indent}branch '{name}': {len(t)} points, {status}{hs} -- "
             f"{t.attrs.get('message', '')}"]
    call = t.attrs.get("call") or {}
    an = (t.attrs.get("analysis") or t.settings.get("analysis", "")
          or str(call.get("function", "")).rpartition(":")[2])
    model = t.attrs.get("model", "")
    lines.append(f"{indent}  {an or 'analysis ?'} of {model or 'model ?'} "
                 f"({_fmt_params(t.parameters)})")
    if t.status == "RUNNING" and not call:
        lines.append(f"{indent}  not resumable: {t.attrs.get('resumable', 'no stored call')}")
    sp = t.special()
    if sp:
        parts = []
        for i, pt in sp:
            f = t.columns.get("F", np.full(len(t), np.nan))[i]
            a = t.columns.get("amplitude", np.full(len(t), np.nan))[i]
            parts.append(f"{pt.label}@{i} (F={f:.6g}, A={a:.6g})")
        lines.append(f"{indent}  special points: " + ", ".join(parts))
    return lines


def run_info(args) -> int:
    """Print what an archive holds."""
    from contband.io.archive import read
    from contband.io.resume import UNFINISHED

    a = read(args.file)
    at = a.attrs
    cmd = at.get("command", "")
    if isinstance(cmd, str) and cmd.startswith("["):
        import json
        cmd = " ".join(json.loads(cmd))
    print(f"archive {a.path}: format_version {a.format_version}, written by contband "
          f"{at.get('contband_version', '?')} on {at.get('host', '?')}")
    print(f"  created {at.get('created', '?')}, updated {at.get('updated', '?')}"
          + (f", resumed {at['resumed']}" if "resumed" in at else ""))
    if cmd:
        print(f"  command: {cmd}")
    unfinished = [n for n, t in a.branches.items() if t.status in UNFINISHED]
    pending = sum(t["status"] != "done" for s in a.surfaces.values() for t in s.tasks)
    if a.writer:
        state = f"being written now ({a.writer})"
    elif unfinished or pending:
        state = (f"interrupted ({len(unfinished)} branch(es), {pending} task(s) unfinished); "
                 f"continue with: contband resume {a.path}")
    else:
        state = "complete"
    if a.recovered:
        state += f"; {a.recovered} change(s) recovered from the journal"
    print(f"  state: {state}")
    for name, t in a.branches.items():
        for line in _branch_lines(name, t, "  "):
            print(line)
        if args.settings:
            print(f"    settings: {t.settings}")
    for name, s in a.surfaces.items():
        counts = {k: sum(t["status"] == k for t in s.tasks) for k in ("done", "failed",
                                                                      "pending")}
        print(f"  surface '{name}' over {s.parameter or '?'}: {len(s.tasks)} tasks, "
              f"{counts['done']} done, {counts['failed']} failed, {counts['pending']} pending")
        for t in s.tasks:
            b = s.branches.get(t["name"])
            what = (f"{len(b)} points, {b.status}" if b is not None else t["status"])
            msg = f" -- {t['message']}" if t["status"] == "failed" else ""
            print(f"    {t['name']}: {what}{msg}")
    if a.modes is not None:
        n = len(next(iter(a.modes["columns"].values()), []))
        print(f"  linear modes of {a.modes['attrs'].get('model', '?')}: {n}")
    names = plottable(a)
    if names:
        print(f"  plottable (contband plot {a.path} --branch NAME):")
        for name, what in names:
            print(f"    {name}: {what}")
    return 0


# -- plot -------------------------------------------------------------------------------
def _axes(t) -> tuple[str, str]:
    s = t.settings
    if s.get("analysis") == "parameter":
        return "lam", "F" if s.get("fixed") == "amplitude" else "amplitude"
    return "F", "amplitude"


def plottable(a) -> list[tuple[str, str]]:
    """``(name, what)`` of everything ``contband plot --branch NAME`` draws in archive ``a``.

    Branches with points (their default axes), surface groups and the index branches of
    surfaces (drawn as surfaces), and the members of surface groups (``group/task``).
    """
    out = []
    for name, t in a.branches.items():
        if "surface" in t.settings:
            group = t.settings["surface"].get("group", "surface")
            out.append((name, f"surface: {len(t.settings['surface'].get('branches', []))} "
                              f"backbones in the group {group}"))
        elif len(t):
            x, y = _axes(t)
            if x == "lam":
                from contband import quantities

                x = quantities.continued(t.settings) or "the parameter"
            out.append((name, f"{len(t)} points, {y} against {x}"))
    for name, s in a.surfaces.items():
        done = sum(1 for b in s.branches.values() if len(b))
        out.append((name, f"surface: {done} backbones over {s.parameter or '?'}"))
        out += [(f"{name}/{k}", f"{len(b)} points, amplitude against F")
                for k, b in s.branches.items() if len(b)]
    return out


def _surface_of(a, name: str):
    """The :class:`~contband.analyses.surface.Surface` of a group or an index branch."""
    from contband.analyses.surface import Surface

    if name in a.surfaces:
        s = a.surfaces[name]
        tasks = [t for t in s.tasks if t["name"] in s.branches and len(s.branches[t["name"]])]
        values = np.array([t["value"] for t in tasks], float)
        branches = [s.branches[t["name"]] for t in tasks]
        order = np.argsort(values)
        amax = max(float(np.max(b.columns["amplitude"])) for b in branches) if branches else 1.0
        settings = dict(s.attrs.get("settings", {}) or {})
        settings.setdefault("amplitude_range", [0.0, amax])
        return Surface(values[order], [branches[i] for i in order], settings), s.parameter
    tables = dict(a.branches)
    tables.update({f"{g}/{k}": b for g, s in a.surfaces.items() for k, b in s.branches.items()})
    prefix = "" if name == "surface" else name.removesuffix(":surface")
    return Surface.from_tables(tables, prefix), "V"


def run_plot(args) -> int:
    """Redraw an archive's branches, or one of its surfaces, into a PNG."""
    from contband.io.archive import read
    from contband.plotting import save_plot, save_surface_plot

    a = read(args.file)
    out = args.out or str(Path(args.file).with_suffix(".png"))
    if not out.lower().endswith(".png"):
        raise ParameterError(f"--out must end in .png, got {out!r}")
    from contband.plotting import check_plot_path

    try:
        check_plot_path(out)
    except ParameterError as exc:  # its messages say --plot
        raise ParameterError(str(exc).replace("--plot", "--out", 1)) from None
    names = dict(plottable(a))
    if args.branch:
        asked = [n.strip() for n in args.branch.split(",") if n.strip()]
        if not asked:
            raise ParameterError(f"--branch must name a branch or surface, got "
                                 f"{args.branch!r}; `contband info {args.file}` lists them")
        bad = [n for n in asked if n not in names]
        if bad:
            raise ParameterError(f"--branch {', '.join(bad)}: not in {args.file}; "
                                 f"`contband info {args.file}` lists the plottable names")
    else:
        asked = [n for n, what in names.items() if not what.startswith("surface")
                 and "/" not in n] or [n for n, what in names.items()
                                       if what.startswith("surface")][:1]
        if not asked:
            raise ParameterError(f"{args.file} has no branches with points to plot")
    surfaces = [n for n in asked if names[n].startswith("surface")]
    if surfaces:
        if len(asked) > 1:
            raise ParameterError("--branch: draw one surface at a time (or branches only)")
        surf, par = _surface_of(a, surfaces[0])
        save_surface_plot(surf, out, title=surfaces[0], parameter=par or "V")
        print(f"wrote {out}")
        return 0
    members = {f"{g}/{k}": b for g, s in a.surfaces.items() for k, b in s.branches.items()}
    tables = [a.branches[n] if n in a.branches else members[n] for n in asked]
    x, y = _axes(tables[0])
    x, y = args.x or x, args.y or y
    keep = [t for t in tables if x in t.columns and y in t.columns]
    for t in tables:
        if t not in keep and args.branch:
            raise ParameterError(f"branch '{t.name}' has no column "
                                 f"{x if x not in t.columns else y!r}; columns: "
                                 f"{', '.join(sorted(t.columns))}")
    if not keep:
        bad = x if x not in tables[0].columns else y
        raise ParameterError(f"no branch of {args.file} has the column {bad!r}; columns of "
                             f"'{tables[0].name}': {', '.join(sorted(tables[0].columns))}")
    skipped = len(tables) - len(keep)
    save_plot(keep, out, x=x, y=y, title=Path(args.file).name if len(keep) > 1 else keep[0].name)
    print(f"wrote {out}" + (f" ({skipped} branch(es) without {x}/{y} left out)"
                            if skipped else ""))
    return 0


# -- resume -----------------------------------------------------------------------------
def run_resume(args) -> int:
    """Continue an interrupted archive."""
    from contband.io.files import check_archive
    from contband.io.resume import resume

    check_archive(args.file)
    check_execution(args)
    on_interrupt(lambda: _unfinished(args.file))
    t0 = time.perf_counter()
    with executor_from_args(args) as ex:
        out = resume(args.file, progress=None if args.quiet else progress_line, **ex)
    for br in out["branches"]:
        print(summary(br, time.perf_counter() - t0))
    if out["tasks"]:
        print(f"computed {out['tasks']} task(s); {len(out['failed'])} failed")
    if not out["branches"] and not out["tasks"]:
        print(f"{args.file}: nothing to resume (complete)")
    if out["written"]:
        print(f"wrote {args.file}")
    if out["stopped"]:
        return stopped(_unfinished(args.file))
    ok = all(b.success for b in out["branches"]) and not out["failed"]
    return 0 if ok else 1


def _unfinished(path) -> str:
    """What a stopped resume left to do: ``N branch(es), M task(s) unfinished; ...``."""
    from contband.io.archive import read
    from contband.io.resume import UNFINISHED

    a = read(path)
    branches = sum(t.status in UNFINISHED for t in a.branches.values())
    tasks = sum(t["status"] != "done" for s in a.surfaces.values() for t in s.tasks)
    return (f"{path} keeps every finished point ({branches} branch(es), {tasks} task(s) "
            f"unfinished); continue with: contband resume {path}")


# -- batch ------------------------------------------------------------------------------
def batch_tasks(model, parameter: str, values, analysis: str, kwargs: dict):
    """One :class:`~contband.execution.Task` per parameter value."""
    from contband.analyses.backbone import backbone
    from contband.analyses.response import forced_response
    from contband.execution import Task

    fn = backbone if analysis == "backbone" else forced_response
    par = model.parameter(parameter)
    tasks = []
    for v in values:
        sysv = model.with_params(**{parameter: par.validate(float(v))})
        kw = dict(kwargs)
        if analysis == "response":
            if not sysv.excitation():
                raise ParameterError(f"--analysis response: model '{model.name}' has no "
                                     f"excitation at {parameter} = {float(v):g}; set force "
                                     f"!= 0 over the whole --values range")
            f0, f1 = kw.pop("frequency_nd")
            kw["frequency"] = (f0 * sysv.frequency_scale(), f1 * sysv.frequency_scale())
        tasks.append(Task(fn, {"system": sysv, **kw}, name=f"{parameter}={float(v):.6g}"))
    return tasks


def _batch_plan(args):
    """Every option of ``batch`` checked: ``(model, values, kwargs, tasks)``."""
    model = build_model(args.model, args.set)
    par = model.parameter(args.parameter)
    if par.kind == "choice":
        raise ParameterError(f"--parameter {args.parameter} takes the values "
                             f"{', '.join(par.choices)}, not a range; batch varies a number")
    p0, p1 = parse_range(args.values, "values")
    values = np.linspace(p0, p1, args.count)
    if par.kind == "int":
        if not np.all(values == np.round(values)):
            raise ParameterError(f"--parameter {args.parameter} is an integer: --values "
                                 f"{args.values} with --count {args.count} gives "
                                 f"non-integer values (e.g. {values[1]:g})")
        if len(set(values)) != len(values):  # pragma: no cover - linspace of distinct ends
            raise ParameterError(f"--values {args.values} repeats integer values")
    check_accuracy_options(args)
    defaults = MODELS[args.model][1]
    kw: dict = {}
    if args.analysis == "backbone":
        refuse_unused(args, "with --analysis backbone (a backbone has no forcing "
                      "frequency)", "frequency")
        kw["amplitude"] = parse_range(args.amplitude or defaults["amplitude"], "amplitude")
    else:
        refuse_unused(args, "with --analysis response (a response is continued in the "
                      "frequency; its amplitude is a result)", "amplitude")
        f0, f1 = parse_range(args.frequency or defaults["frequency"], "frequency")
        if min(f0, f1) <= 0:
            raise ParameterError(f"--frequency must be positive, got {f0:g}:{f1:g}")
        kw["frequency_nd"] = (f0, f1)
    kw["harmonics"] = parse_harmonics(args.harmonics)
    if args.max_points is not None:
        kw["max_points"] = args.max_points
    kw.update(tol=args.tol, eps2=args.eps2, **budget_kwargs(args))
    if args.out:
        from contband.io.archive import check_output

        check_output(args.out, force=args.force)
    if args.plot:
        from contband.plotting import check_plot_path

        check_plot_path(args.plot)
    tasks = batch_tasks(model, args.parameter, values, args.analysis, kw)
    for task in (tasks[0], tasks[-1]):  # what the analysis refuses would fail every task
        _check_task(task)
    check_tasks(args, model, kw, len(tasks), args.analysis)
    return model, values, kw, tasks


def _check_task(task) -> None:
    """The argument checks the batch's analysis makes before computing, made now."""
    from contband.analyses._common import (
        check_arguments,
        check_harmonics,
        check_memory,
        check_range,
        harmonic_control,
    )

    kw = dict(task.kwargs)
    system = kw["system"]
    common = {k: kw[k] for k in ("harmonics", "tol", "eps2", "max_points") if k in kw}
    check_arguments(system=system, **common)
    h_range = kw.get("h_range", (4, 32))
    check_harmonics(kw.get("harmonics", "auto"), kw.get("eps2"), h_range)
    check_memory(system, harmonic_control(kw.get("harmonics", "auto"), kw.get("eps2"),
                                          h_range, kw.get("tol")))
    if "amplitude" in kw:
        a0, a1 = check_range("amplitude", kw["amplitude"])
        if not 0 <= a0 < a1:
            raise ParameterError(f"--amplitude must satisfy 0 <= A0 < A1, got {a0:g}:{a1:g}")
    if "frequency" in kw:
        check_range("frequency", kw["frequency"], positive=True)


def run_batch(args) -> int:
    """Backbones (or responses) over ``--count`` values of ``--parameter``."""
    model, values, kw, tasks = _batch_plan(args)
    writer = None
    if args.out:
        from contband.io.archive import ArchiveWriter
        writer = ArchiveWriter(args.out, force=args.force)
    from contband.cli.trace import kept_in

    on_interrupt(lambda: kept_in(writer) if writer is not None
                 else "nothing was kept (no --out)")
    t0 = time.perf_counter()
    results: dict[int, object] = {}
    cut = False
    try:
        with executor_from_args(args) as ex:
            from contband.execution import run_tasks

            store = None
            if writer is not None:
                store = writer.surface(f"{args.analysis}_vs_{args.parameter}", tasks,
                                       parameter=args.parameter, values=values)

            def on_result(i, task, result):
                if store is not None:
                    store(i, task, result)
                results[i] = result
                what = (f"{len(result)} points, {result.message}" if hasattr(result, "points")
                        else f"failed: {result.error}")
                log.info("%3d/%d %s: %s", len(results), len(tasks), task.name, what)

            try:
                run_tasks(tasks, on_result=on_result, **ex)
            except KeyboardInterrupt:
                cut = True
        if writer is not None:
            writer.close()
    except BaseException:
        if writer is not None:
            writer.__exit__(*sys.exc_info())
        raise
    ok = _batch_table(args, values, [results.get(i) for i in range(len(tasks))],
                      time.perf_counter() - t0)
    if writer is not None:
        print(f"wrote {args.out}")
    if args.plot and not cut:
        from contband.plotting import save_plot
        branches = [r for r in results.values() if hasattr(r, "points")]
        save_plot(branches, args.plot, x="F", y="amplitude",
                  title=f"{args.analysis} {args.model} over {args.parameter}")
        print(f"wrote {args.plot}")
    if cut:
        return stopped(kept_in(writer) if writer is not None else
                       f"{len(results)} of {len(tasks)} branches are in the table above "
                       "(no --out)")
    return 0 if ok else 1


def _batch_table(args, values, results, elapsed: float) -> bool:
    """Print one row per value; True when every branch succeeded."""
    p0, p1 = values[0], values[-1]
    print(f"{len(values)} {args.analysis}s over {args.parameter} = {p0:g}..{p1:g} in "
          f"{elapsed:.2f} s")
    print(f"{args.parameter:>12} {'points':>7} {'F(end)':>11} {'A(end)':>11}  status")
    ok = True
    for v, r in zip(values, results):
        if r is None:
            print(f"{v:12.6g} {'-':>7} {'':11} {'':11}  not computed (interrupted)")
            ok = False
        elif hasattr(r, "points"):
            d = r.points[-1].data if r.points else {}
            print(f"{v:12.6g} {len(r):7d} {d.get('F', np.nan):11.6g} "
                  f"{d.get('amplitude', np.nan):11.6g}  {r.message}")
            ok &= r.status.conclusive
        else:
            print(f"{v:12.6g} {'-':>7} {'':11} {'':11}  failed: {r.error}")
            ok = False
    return ok
