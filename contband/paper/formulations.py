"""[KL09] §4.2: curve AB (Fig. 3), cost (Table 1) and differences (Figs. 4-5) of the formulations.

Curve AB is the forced response of the band in air at V = 0.5 near its fundamental,
8 harmonics, a mid-span point force, on the paper's fluid mesh layout
(``fluid_mesh="paper"``: 2872 fluid DOFs at level 1 against the paper's 2860). The paper
gives neither the force nor a structural damping; we use 0.5 N and a mass-proportional
damping of 0.5 N s/m² (without damping the closed air box is lossless and the curve is
unbounded), which puts the peak near A/L = 0.01 as in the paper's Fig. 3.

* **Fig. 4** (the exact reformulations, and the paper's diagonal modal damping): every
  curve locates its crossings of common amplitude levels (``report_amplitude``, points
  labelled ``UA``) and the k-th crossing of a level is compared with the k-th crossing on
  the reference, the full model (the decomposed one in ``--quick``, which equals it to
  round-off); the errors are drawn in the reference's arclength order.
* **Fig. 5** (truncated fluid mode sets, with and without the static correction): a
  truncated model resonates elsewhere (10 modes without the correction: F = 0.55 against
  0.25), so it is compared by *like quantities*: its linear frequency, and the peak and
  the upper fold of its own curve AB, traced over the window around its own resonance.
* **Table 1**: each formulation with the solver that does its linear solves; the
  decomposed model both with the certified reduced basis (our default) and with one
  sparse LU per harmonic and frequency (``fluid_solver="direct"``, the paper's procedure),
  timed on the first points of the curve and extrapolated per point (``--full``: the
  whole curve); wall and CPU times of this process.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from contband._core.errors import ContbandError
from contband.analyses.response import forced_response
from contband.paper._common import fluid_text, settings
from contband.paper.context import Context
from contband.paper.results import Section, Value, markdown_table
from contband.systems.fluid import band as band_module
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.linear_air import linear_frequency

VELOCITY, FORCE, DAMPING, HARMONICS = 0.5, 0.5, 0.5, 8
F_RANGE = (0.22, 0.31)
#: Fig. 4 models: name -> BandInAir parameters ("diagonal damping" is [KL09] Eq. 23).
FIG4 = {"decomposed": {"formulation": "decomposed"},
        "modal": {"formulation": "modal"},
        "modal, diagonal damping": {"formulation": "modal", "modal_damping": "diagonal"}}
#: What does the linear solves of each timed model (Table 1).
SOLVERS = {
    "full": "pressures are HB unknowns (Eq. 10); each Newton step eliminates them by a "
            "block Schur complement per harmonic and symmetry class (sparse LU of the "
            "loaded quarter of the fluid)",
    "decomposed, direct": "per-harmonic condensation (Eqs. 14-22), one sparse LU of the "
                          "fluid per harmonic and frequency: the paper's procedure",
    "decomposed": "per-harmonic condensation through a certified reduced basis (residual "
                  "<= 1e-8; a sparse LU only to enrich it): our default",
    "modal": "all fluid modes of the loaded symmetry class (one dense eigenproblem, "
             "timed apart), then the reduced basis on the modal matrices",
}
#: Resolution per mode: fluid level, radiations run with the full model, Fig. 5 mode
#: counts, amplitude levels compared, points of the direct-solver timing (None: all).
SETTINGS = {
    "quick": dict(level=0, full=(), modes=(10, 50), n_levels=8, direct_points=4),
    "default": dict(level=1, full=("none", "all"), modes=(10, 50, 200, 600), n_levels=16,
                    direct_points=6),
    "full": dict(level=1, full=("none", "all"), modes=(10, 50, 200, 600), n_levels=24,
                 direct_points=None),
}


@dataclass
class Run:
    """One traced curve AB with its times (wall and CPU of this process, seconds)."""

    branch: object
    wall: float
    cpu: float
    setup: float = 0.0  # the fluid modal analysis (modal), timed apart

    @property
    def per_point(self) -> float:
        """CPU seconds per continuation point."""
        return self.cpu / max(1, len(self.branch))


def _system(level: int, **parameters) -> BandInAir:
    return BandInAir(velocity=VELOCITY, force=FORCE, damping=DAMPING, mesh_level=level,
                     fluid_mesh="paper", **parameters)


def curve_ab(level: int, name: str, amplitudes=(), scale: float = 1.0,
             max_points: int | None = None, **parameters) -> Run:
    """Trace curve AB over ``F_RANGE`` times ``scale``.

    The fluid caches are cleared first, so that the time includes building the reduced
    bases (decomposed) or the modal analysis (modal, timed apart as in Table 1).
    """
    for cached in (band_module._modes, band_module._basis, band_module._modal_basis):
        cached.cache_clear()
    t0 = time.perf_counter()
    system = _system(level, **parameters)
    if parameters.get("formulation") == "modal":
        band_module._modes(system._key, int(system.p["n_modes"]))
    setup = time.perf_counter() - t0
    w = (F_RANGE[0] * scale * system.omega_l0, F_RANGE[1] * scale * system.omega_l0)
    t1, c1 = time.perf_counter(), time.process_time()
    branch = forced_response(system, w, harmonics=HARMONICS, name=name,
                             report_amplitude=amplitudes, max_points=max_points)
    run = Run(branch, time.perf_counter() - t1, time.process_time() - c1, setup)
    branch.settings["seconds"] = run.wall
    if system.p["formulation"] == "full":  # the archive keeps the string's coefficients
        branch.settings["archived_dofs"] = system.string.n_dof
        branch.settings["archived_dofs_note"] = ("coefficients of the string's DOFs only; "
                                                 "the pressures are not archived")
    return run


def crossings(branch, levels) -> dict[tuple[int, int, int], tuple[float, float, float]]:
    """``{(level index, part, k): (A/L, F, s)}`` of the crossings of the amplitude levels.

    ``part`` is where on the curve the crossing lies: 0 before its peak (rising), 1 on
    the overhang between the peak and the lower fold, 2 after the lower fold (falling);
    ``k`` counts the crossings of a level within that part. Two curves' crossings pair up
    by this key, so a level that one curve crosses on its rising part and the other does
    not (it starts above it) is not compared with the other's falling part.
    """
    s_peak, s_fold = parts_of(branch)
    out, seen = {}, {}
    for _, p in branch.special("UA"):
        a = float(p.data["amplitude"])
        i = int(np.argmin(np.abs(np.asarray(levels) - a)))
        part = 0 if p.s <= s_peak else 1 if p.s <= s_fold else 2
        k = seen.get((i, part), 0)
        seen[(i, part)] = k + 1
        out[(i, part, k)] = (a, float(p.data["F"]), float(p.s))
    return out


def frequency_error(ref, other, levels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A/L, 100 (F - F_ref)/F_ref, s)`` at the reference's crossings, in arclength order.

    ``s`` (increasing) is the reference's arclength there; NaN where ``other`` lacks that
    crossing.
    """
    r, o = crossings(ref, levels), crossings(other, levels)
    keys = sorted(r, key=lambda k: r[k][2])
    amp = np.array([r[k][0] for k in keys])
    err = np.array([100.0 * (o[k][1] - r[k][1]) / r[k][1] if k in o else np.nan
                    for k in keys])
    return amp, err, np.array([r[k][2] for k in keys])


def features(branch) -> dict[str, float]:
    """The peak (``AM``) and the folds (``LP``, upper = larger amplitude) of a curve AB."""
    am = [p for _, p in branch.special("AM")]
    lp = sorted((p for _, p in branch.special("LP")), key=lambda p: -p.data["amplitude"])
    peak = max(am, key=lambda p: p.data["amplitude"]) if am else max(
        branch.points, key=lambda p: p.data["amplitude"])
    out = {"F_peak": float(peak.data["F"]), "A_peak": float(peak.data["amplitude"]),
           "F_fold_upper": float(lp[0].data["F"]) if lp else math.nan,
           "F_fold_lower": float(lp[1].data["F"]) if len(lp) > 1 else math.nan}
    out["folds"] = len(lp)
    return out


def _worst(err: np.ndarray) -> float:
    return float(np.nanmax(np.abs(err))) if np.isfinite(err).any() else float("nan")


def linear_f(level: int, **parameters) -> float:
    """Undamped linear coupled F at V = 0.5 of one fluid model (the paper's mesh layout)."""
    return linear_frequency(BandInAir(velocity=VELOCITY, mesh_level=level, fluid_mesh="paper",
                                      **parameters))[0]


def truncated(trunc, ref: Run, ref_lin: float) -> list[dict]:
    """Fig. 5 rows: per mode count and static correction, the like quantities and errors.

    ``trunc``: ``(modes, static correction, linear F, Run)``; each truncated model's curve
    AB was traced over ``F_RANGE`` scaled by its own linear frequency (it resonates where
    its fluid puts it).
    """
    fr = features(ref.branch)
    rows = []
    for m, sc, lin, run in trunc:
        row = {"modes": m, "static_correction": sc, "F_linear": lin,
               **features(run.branch), "run": run}
        for k, fk in (("F_linear", ref_lin), ("F_peak", fr["F_peak"]),
                      ("F_fold_upper", fr["F_fold_upper"])):
            row["error_" + k] = 100.0 * (row[k] / fk - 1.0)
        rows.append(row)
    return rows


def _monotone(rows, sc: str, key: str) -> bool:
    e = [abs(r["error_" + key]) for r in rows if r["static_correction"] == sc]
    return all(a > b for a, b in zip(e, e[1:]))


def curve_task(level: int, name: str, amplitudes=(), scale: float = 1.0,
               max_points: int | None = None, parameters: dict | None = None) -> Run:
    """:func:`curve_ab` as a task of :func:`contband.execution.run_tasks` (a worker).

    The branch's run-time context is dropped (it does not pickle and a finished curve does
    not need it).
    """
    run = curve_ab(level, name, amplitudes, scale, max_points, **(parameters or {}))
    run.branch.context = {}
    return run


def _run_all(ctx: Context, jobs: list[tuple[str, dict]]) -> dict[str, Run]:
    """``{name: Run}`` of independent curve AB tasks, in parallel over the run's workers.

    The longest (the full model) first, so that the workers finish together. A task that
    failed stops the section with its reason.
    """
    from contband.execution import Task, run_tasks

    tasks = [Task(curve_task, kw, name) for name, kw in jobs]
    out = {}
    for t, r in zip(tasks, run_tasks(tasks, **ctx.execution)):
        if not isinstance(r, Run):
            raise ContbandError(f"formulations: curve AB '{t.name}' failed: "
                                f"{getattr(r, 'error', r)}")
        out[t.name] = r
    return out


def _trace_all(ctx: Context, cfg: dict, ref_lin: float) -> tuple[dict, dict, np.ndarray, list]:
    """Every curve AB of the section, the independent ones in parallel.

    Returns ``(runs, errors, levels, truncated)``: ``runs[(model, radiation)]``;
    ``errors[radiation][model] = (A/L, %, s)`` against the reference of that radiation
    (``runs[("reference", radiation)]``, the full model where it is run), and
    ``errors["all"]["reference, radiation"]``: the reference with radiation against the one
    without, at the same amplitudes (the paper's "the boundary damping increases the
    frequencies"). Every curve of Fig. 4 locates the same amplitude levels, inside the
    range both references cover; ``truncated`` holds the Fig. 5 models
    ``(modes, static correction, linear F, Run)``; ``runs["direct"]`` the direct solver.
    """
    level = cfg["level"]
    ctx.log(f"formulations: amplitude range of curve AB (fluid level {level})")
    probes = _run_all(ctx, [(f"probe_{rad}", dict(level=level, name="probe",
                                                  parameters={"radiation": rad}))
                            for rad in ("none", "all")])
    amps = [p.branch.column("amplitude") for p in probes.values()]
    lo, hi = max(a.min() for a in amps), min(a.max() for a in amps)
    levels = np.geomspace(1.05 * lo, 0.98 * hi, cfg["n_levels"])
    jobs, keys = [], {}
    for rad in ("none", "all"):
        ref_form = "full" if rad in cfg["full"] else "decomposed"
        keys[(ref_form, rad)] = f"AB_{ref_form}_{rad}"
        for label in FIG4:
            if label == ref_form or (rad == "none" and "diagonal" in label):
                continue  # no damping matrix to approximate without radiation
            keys[(label, rad)] = f"AB_{label}_{rad}".replace(", ", "_").replace(" ", "_")
    for (label, rad), name in keys.items():
        p = dict(FIG4.get(label, {"formulation": label}), radiation=rad)
        jobs.append((name, dict(level=level, name=name, amplitudes=levels, parameters=p)))
    trunc = []
    for m in cfg["modes"]:
        for sc in ("no", "yes"):
            p = {"formulation": "modal", "n_modes": m, "static_correction": sc}
            lin = linear_f(level, **p)
            name = f"AB_modal_{m}_modes_static_correction_{sc}_none"
            trunc.append((m, sc, lin, name))
            jobs.append((name, dict(level=level, name=name, scale=lin / ref_lin,
                                    parameters={**p, "radiation": "none"})))
    n = cfg["direct_points"]
    direct = dict(formulation="decomposed", fluid_solver="direct", radiation="none")
    jobs.append(("direct", dict(level=level, name="AB_decomposed_direct_none", max_points=n,
                                amplitudes=levels if n is None else (), parameters=direct)))
    if n is not None:
        jobs.append(("reduced_same_points", dict(level=level, name="timing", max_points=n,
                                                 parameters={"formulation": "decomposed",
                                                             "radiation": "none"})))
    jobs.sort(key=lambda j: j[1].get("parameters", {}).get("formulation") != "full")
    ctx.log(f"formulations: {len(jobs)} curves AB ({', '.join(cfg['full']) or 'no'} full "
            f"model), {ctx.execution.get('workers', 1) or 1} worker(s)")
    done = _run_all(ctx, jobs)
    runs = {k: done[name] for k, name in keys.items()}
    for rad in ("none", "all"):
        runs[("reference", rad)] = runs[("full" if rad in cfg["full"] else "decomposed", rad)]
    runs["direct"] = done["direct"]
    if "reduced_same_points" in done:
        runs["reduced_same_points"] = done["reduced_same_points"]
    errors: dict = {"none": {}, "all": {}}
    for (label, rad), r in ((k, v) for k, v in runs.items() if isinstance(k, tuple)):
        if label != "reference" and r is not runs[("reference", rad)]:
            errors[rad][label] = frequency_error(runs[("reference", rad)].branch, r.branch,
                                                 levels)
    errors["all"]["reference, radiation"] = frequency_error(
        runs[("reference", "none")].branch, runs[("reference", "all")].branch, levels)
    return runs, errors, levels, [(m, sc, lin, done[name]) for m, sc, lin, name in trunc]


def _direct(cfg: dict, runs: dict) -> dict:
    """The decomposed model with one sparse LU per harmonic and frequency (the paper's way).

    Timed on the first ``direct_points`` points (the reduced basis on the same points beside
    it) and extrapolated per point to the whole curve; ``--full`` (None) traces it all.
    """
    n = cfg["direct_points"]
    d = runs["direct"]
    total = len(runs[("decomposed", "none")].branch) if ("decomposed", "none") in runs \
        else len(runs[("reference", "none")].branch)
    out = {"run": d, "points": len(d.branch), "total_points": total,
           "cpu_total": d.cpu if n is None else d.per_point * total,
           "extrapolated": n is not None}
    if n is not None:
        out["reduced_same_points"] = runs["reduced_same_points"]
    return out


def run(ctx: Context) -> Section:
    """Table 1 and Figs. 3-5 at this run's resolution."""
    cfg = SETTINGS[ctx.mode]
    level = cfg["level"]
    sec = Section("formulations", "Curve AB, Table 1 and Figs. 3-5: the three fluid "
                                  "formulations (§4.2)")
    t_start = time.perf_counter()
    ref_lin = linear_f(level, formulation="decomposed")
    runs, errors, levels, trunc = _trace_all(ctx, cfg, ref_lin)
    direct = _direct(cfg, runs)
    rows5 = truncated(trunc, runs[("reference", "none")], ref_lin)
    all_modes = {"F_linear": linear_f(level, formulation="modal"),
                 **features(runs[("modal", "none")].branch)}
    for br in {id(r.branch): r.branch for k, r in runs.items()
               if isinstance(k, tuple) and k[0] != "reference"}.values():
        sec.branches.append(br)
    sec.branches += [r["run"].branch for r in rows5]
    if not direct["extrapolated"]:
        sec.branches.append(direct["run"].branch)
    system = BandInAir(mesh_level=level, fluid_mesh="paper")
    where = settings(system.p["n_elements"], fluid_text(system), HARMONICS)
    _values(sec, cfg, runs, errors, direct, rows5, system, where)
    sec.tables += _tables(cfg, runs, errors, direct, rows5, all_modes, ref_lin)
    sec.text += _text(cfg, runs, levels, direct, rows5, system)
    sec.data.update(errors=errors, truncated=[{k: v for k, v in r.items() if k != "run"}
                                              for r in rows5], all_modes=all_modes,
                    reference_linear=ref_lin)
    sec.figures.append((_fig3(ctx, runs), "Fig. 3: curve AB, A/L against F, without and "
                                          "with radiation damping"))
    sec.figures.append((_fig4(ctx, errors, cfg, runs), "Fig. 4: frequency difference from the "
                        f"{'full' if cfg['full'] else 'decomposed'} model along curve AB, "
                        "rigid walls and radiation on all faces; right: the change the "
                        "radiation makes at equal amplitude"))
    sec.figures.append((_fig5(ctx, rows5, all_modes, ref_lin, runs), "Fig. 5: truncated "
                        "fluid mode sets compared by like quantities: the linear F and the "
                        "peak and upper fold of each model's own curve AB"))
    sec.seconds = time.perf_counter() - t_start
    return sec


def _values(sec, cfg, runs, errors, direct, rows5, system, where) -> None:
    level = cfg["level"]
    n_fluid, n_s = system.n_fluid, system.string.n_dof
    where_all = settings(system.p["n_elements"],
                         fluid_text(system.with_params(radiation="all")), HARMONICS)
    v = sec.values
    v["n_fluid"] = Value(n_fluid, where, "the paper's layout; its 2860 probably counts the "
                         "slit edges once" if level == 1 else "coarse level of --quick")
    v["n_structure"] = Value(n_s, where, "w and u at 11 interior nodes")
    v["n_unknowns"] = Value((n_fluid + n_s) * (2 * HARMONICS + 1), where,
                            "(fluid + structure DOFs) x (2H + 1)")
    note = "CPU time of the worker that traced it, this machine; paper: Matlab on 16 cores"
    full = runs.get(("full", "none"))
    v["t_full"] = (Value(full.cpu, where, note + "; solver: " + SOLVERS["full"]) if full else
                   Value(None, where, "the full model is run only without --quick (the "
                         "decomposed model equals it exactly)"))
    red = runs[("decomposed", "none")] if ("decomposed", "none") in runs else runs[
        ("reference", "none")]
    how = (f"extrapolated from its first {direct['points']} points to the curve's "
           f"{direct['total_points']}" if direct["extrapolated"] else "the whole curve")
    v["t_decomposed"] = Value(direct["cpu_total"], where,
                              f"{note}; fluid_solver=direct (one sparse LU per harmonic and "
                              f"frequency, as the paper), {how}; our default reduced basis: "
                              f"{red.cpu:.3g} s")
    modal = runs[("modal", "none")]
    v["t_modal"] = Value(modal.cpu, where, note + "; all fluid modes of the loaded class")
    v["t_modal_analysis"] = Value(modal.setup, where, "dense eigenproblem of one symmetry "
                                  "class (wall time)")
    if full:
        v["speedup_decomposed"] = Value(direct["cpu_total"] / full.cpu, where,
                                        "direct condensation over our full model, which "
                                        "eliminates the pressures per harmonic and class "
                                        "instead of solving all 49 k unknowns at once")
        v["speedup_modal"] = Value(modal.cpu / full.cpu, where, "modal over our full model")
    ref_all = "full" if "all" in cfg["full"] else "decomposed"
    fig4 = [k for k in FIG4 if k in errors["all"]]
    v["fig4_max_error"] = Value(
        max(_worst(errors["all"][k][1]) for k in fig4), where_all + f"; reference {ref_all}",
        "only the paper's diagonal modal damping (Eq. 23) approximates; decomposed and "
        "all-modes modal are exact reformulations")
    exact = [k for k in ("decomposed", "modal") if k in errors["none"]]
    v["fig4_error_no_radiation"] = Value(
        max(_worst(errors["none"][k][1]) for k in exact), where,
        "round-off and the continuation's tolerance: the condensation is exact")
    parts = []
    for sc in ("no", "yes"):
        e = [f"{r['error_F_peak']:+.3g}" for r in rows5 if r["static_correction"] == sc]
        parts.append(f"{'with' if sc == 'yes' else 'without'} the static correction "
                     f"{' / '.join(e)} %")
    mono = all(_monotone(rows5, sc, k) for sc in ("no", "yes")
               for k in ("F_linear", "F_peak"))
    v["fig5_all_modes"] = Value(
        None, where, "errors of the peak frequency of each model's own curve AB for "
        f"{' / '.join(str(m) for m in cfg['modes'])} modes; "
        + ("monotone in the number of modes" if mono else "NOT monotone in the number of "
           "modes (see the section)") + "; the paper's statement holds for the plain modal "
        "sum, the static correction removes the need for all modes",
        text="; ".join(parts))



def _tables(cfg, runs, errors, direct, rows5, all_modes, ref_lin) -> list[str]:
    out = []
    rows = []
    for (label, rad), r in ((k, v) for k, v in runs.items() if isinstance(k, tuple)):
        if label == "reference":
            continue
        err = ("reference" if r is runs[("reference", rad)]
               else f"{_worst(errors[rad][label][1]):.2e}")
        rows.append([label, rad, len(r.branch), f"{r.cpu:.3g}", f"{r.wall:.3g}", err])
    out.append("Curve AB per model (CPU and wall seconds of the process that traced it; "
               "differences at the "
               "located crossings of common amplitude levels):\n\n" + markdown_table(
                   ["model", "radiation", "points", "CPU [s]", "wall [s]",
                    "max abs dF/F vs reference [%]"], rows))
    full = runs.get(("full", "none"))
    red = runs.get(("decomposed", "none")) or runs[("reference", "none")]
    modal = runs[("modal", "none")]
    d = direct
    same = d.get("reduced_same_points")
    drow = (f"{d['cpu_total']:.3g} (measured {d['run'].cpu:.3g} s on the first "
            f"{d['points']} points, {d['run'].per_point:.3g} s per point; the reduced basis "
            f"{same.cpu:.3g} s on the same points)" if d["extrapolated"]
            else f"{d['cpu_total']:.3g}")
    rows = [["full coupled", SOLVERS["full"], 86873,
             f"{full.cpu:.3g}" if full else "not run (--quick)", len(full.branch) if full else "-"],
            ["decomposed", SOLVERS["decomposed, direct"], 862, drow,
             d["total_points"] if d["extrapolated"] else d["points"]],
            ["decomposed", SOLVERS["decomposed"], "-", f"{red.cpu:.3g}", len(red.branch)],
            ["decomposed and mode superposed: periodic solution", SOLVERS["modal"], 84,
             f"{modal.cpu:.3g}", len(modal.branch)],
            ["decomposed and mode superposed: modal analysis", "dense eigenproblem of the "
             "loaded symmetry class", 294, f"{modal.setup:.3g}", "-"]]
    how = ("extrapolated per point from the first points" if d["extrapolated"]
           else "the whole curve")
    out.append("Table 1 (curve AB without radiation; CPU seconds of the worker process, this "
               f"machine; the direct condensation: {how}):\n\n" + markdown_table(
                   ["model", "solver", "[KL09] cpu [s]", "ours, CPU [s]", "points"], rows))
    rows = []
    for r in rows5:
        fold = (f"{r['F_fold_upper']:.4f}", f"{r['error_F_fold_upper']:+.3g}") if r["folds"] \
            else (f"no fold (peak A/L = {r['A_peak']:.4f})", "–")
        rows.append([r["modes"], r["static_correction"], f"{r['F_linear']:.4f}",
                     f"{r['error_F_linear']:+.3g}", f"{r['F_peak']:.4f}",
                     f"{r['error_F_peak']:+.3g}", *fold, len(r["run"].branch)])
    ref = features(runs[("reference", "none")].branch)
    rows.append(["all (of the loaded class)", "-", f"{all_modes['F_linear']:.4f}",
                 f"{100 * (all_modes['F_linear'] / ref_lin - 1):+.1e}",
                 f"{all_modes['F_peak']:.4f}",
                 f"{100 * (all_modes['F_peak'] / ref['F_peak'] - 1):+.1e}",
                 f"{all_modes['F_fold_upper']:.4f}",
                 f"{100 * (all_modes['F_fold_upper'] / ref['F_fold_upper'] - 1):+.1e}", "-"])
    out.append(
        f"Fig. 5 by like quantities (rigid walls; each truncated model's curve AB traced over "
        f"{F_RANGE[0]}…{F_RANGE[1]} times its own linear F over the reference's {ref_lin:.4f}; "
        f"reference peak F = {ref['F_peak']:.4f}, upper fold F = {ref['F_fold_upper']:.4f}; "
        "errors in %):\n\n" + markdown_table(
            ["fluid modes", "static correction", "linear F", "error", "peak F", "error",
             "upper fold F", "error", "points"], rows))
    out.append(_damping_table(cfg, runs))
    return out


def _damping_table(cfg, runs) -> str:
    """'Boundary damping increases the frequencies': the reference with and without it."""
    rows = []
    a, b = features(runs[("reference", "none")].branch), features(runs[("reference", "all")].branch)
    lin = radiation_linear(cfg["level"])
    for key, name in (("F_peak", "peak F"), ("A_peak", "peak A/L"),
                      ("F_fold_upper", "upper fold F"), ("F_fold_lower", "lower fold F")):
        rows.append([name, f"{a[key]:.5f}", f"{b[key]:.5f}",
                     f"{100 * (b[key] / a[key] - 1):+.3f} %"])
    rows.append(["linear F (coupled mode, undamped band)", f"{lin['none']:.5f}",
                 f"{lin['all']:.5f}", f"{100 * (lin['all'] / lin['none'] - 1):+.2e} %"])
    ref = "full" if cfg["full"] else "decomposed"
    return (f"'The boundary damping increases the frequencies' ([KL09] §4.2), on the {ref} "
            "model (curve AB; radiation on all six outer faces against rigid walls):\n\n"
            + markdown_table(["quantity", "rigid walls", "radiation", "change"], rows))


def _text(cfg, runs, levels, direct, rows5, system) -> list[str]:
    level = cfg["level"]
    n_class = band_module._modes(system._key, 0)[0].size
    ref = "full" if cfg["full"] else "decomposed"
    full = runs.get(("full", "none"))
    d = direct
    out = [
        f"Curve AB: band in air, V = {VELOCITY}, H = {HARMONICS}, force {FORCE} N at mid-span, "
        f"mass-proportional damping {DAMPING} N s/m² (the paper gives neither), F = "
        f"{F_RANGE[0]} ... {F_RANGE[1]}, fluid_mesh=paper level {level} ({system.n_fluid} "
        f"fluid DOFs); reference: the {ref} model. The all-modes modal model uses the "
        f"{n_class} fluid modes of the symmetry class the band loads; a truncated set is the "
        "lowest modes of the whole fluid (the paper's count).",
        _radiation_text(ref, runs, levels, cfg),
        "**Table 1.** " + (
            f"Our full model takes {full.cpu:.3g} s, the direct condensation (the paper's "
            f"decomposed procedure) {d['cpu_total']:.3g} s"
            + (" (extrapolated per point)" if d["extrapolated"] else "")
            + f", the modal model {runs[('modal', 'none')].cpu:.3g} s and the reduced basis "
            f"{(runs.get(('decomposed', 'none')) or runs[('reference', 'none')]).cpu:.3g} s. "
            "The paper's ordering decomposed ≫ modal (862 against 84 s) is the direct "
            "condensation's against the modal model's; our full model is cheaper than the "
            "direct condensation because it eliminates the pressures per harmonic and "
            "symmetry class inside one Newton step instead of factorizing the 49 k coupled "
            "unknowns, so the paper's 'one hundredth' is not reproduced by it."
            if full else "The full model runs without --quick only."),
    ]
    mono = {sc: all(_monotone(rows5, sc, k) for k in ("F_linear", "F_peak"))
            for sc in ("no", "yes")}
    out.append(
        "**Fig. 5.** Without the static correction a truncated set misses the quasi-static "
        "added mass of the omitted modes and resonates far above the reference: linear F "
        + ", ".join(f"{r['error_F_linear']:+.0f} %" for r in rows5
                    if r["static_correction"] == "no")
        + f" for {', '.join(str(m) for m in cfg['modes'])} modes, "
        + ("falling monotonically with the number of modes" if mono["no"] else
           "not monotone in the number of modes")
        + "; the peak and fold frequencies of each model's own curve AB follow. With the "
        "static correction the errors are "
        + ", ".join(f"{r['error_F_peak']:+.1e}" for r in rows5 if r["static_correction"] == "yes")
        + " % on the peak" + ("" if mono["yes"] else " (not monotone: near round-off, the "
                              "remaining error is the dynamic part of the omitted modes)")
        + ". So the paper's 'accuracy demands all the fluid eigenmodes' holds for the plain "
        "modal sum; the residual flexibility makes 10 modes enough.")
    return out


def radiation_linear(level: int) -> dict[str, float]:
    """Undamped-band linear F at V = 0.5 with rigid walls and with radiation on all faces."""
    return {rad: linear_frequency(BandInAir(velocity=VELOCITY, mesh_level=level,
                                            fluid_mesh="paper", radiation=rad))[0]
            for rad in ("none", "all")}


def parts_of(branch) -> tuple[float, float]:
    """Arclengths of a curve AB's peak and of its lower fold (the end of the overhang)."""
    f = features(branch)
    s_peak = next(p.s for p in branch.points if p.data["F"] == f["F_peak"])
    lp = [p.s for _, p in branch.special("LP")]
    return float(s_peak), float(max(lp)) if lp else float(s_peak)


def radiation_at_equal_amplitude(none, rad, levels) -> dict[str, np.ndarray]:
    """% change of F by the radiation at equal amplitude, before the peak and after the fold.

    The rising part of curve AB (before the peak) and the falling part after the lower
    fold, each crossing paired with the other curve's crossing of the same level on the
    same part (:func:`crossings`); the overhang between them is left out (the damped
    peak is lower: its overhang is shorter).
    """
    r, o = crossings(none, levels), crossings(rad, levels)
    out = {"rising": [], "falling": []}
    for k, (_, f, _) in sorted(r.items(), key=lambda kv: kv[1][2]):
        if k in o and k[1] != 1:
            out["rising" if k[1] == 0 else "falling"].append(100.0 * (o[k][1] / f - 1.0))
    return {k: np.array(v) for k, v in out.items()}


def _radiation_text(ref: str, runs: dict, levels, cfg: dict) -> str:
    lin = radiation_linear(cfg["level"])
    a, b = (features(runs[("reference", r)].branch) for r in ("none", "all"))
    d = radiation_at_equal_amplitude(runs[("reference", "none")].branch,
                                     runs[("reference", "all")].branch, levels)
    dl = 100 * (lin["all"] / lin["none"] - 1)
    rng = {k: (f"{v.min():+.2g} … {v.max():+.2g} %" if v.size else "no common crossing")
           for k, v in d.items()}
    up = all((v > 0).all() for v in d.values())
    return (
        f"**Radiation damping.** [KL09]: 'the boundary damping increases the frequencies' "
        f"(its Fig. 4: the full model with against without it, at equal amplitude). On the "
        f"{ref} model the radiation condition on all faces raises the linear frequency by "
        f"{dl:+.2g} % (the coupled mode, {lin['none']:.5f} → {lin['all']:.5f}); at equal "
        f"amplitude it changes F by {rng['rising']} on the rising part of curve AB and by "
        f"{rng['falling']} after the lower fold; the peak moves from F = {a['F_peak']:.4f}, "
        f"A/L = {a['A_peak']:.4f} to {b['F_peak']:.4f}, {b['A_peak']:.4f}: the damping "
        "lowers the resonance and with it, on a hardening curve, the peak frequency. "
        + ("So the statement holds for the linear frequency and at equal amplitude; the "
           "lower peak frequency of Fig. 3 is the lower peak."
           if up and dl > 0 else "So the statement holds "
           + ("for the linear frequency, not everywhere at equal amplitude." if dl > 0
              else "neither for the linear frequency nor at equal amplitude.")))


# -- figures --------------------------------------------------------------------------------
def _fig3(ctx: Context, runs) -> str:
    from contband.plotting import new_axes, plot_branch, special_legend

    ax = new_axes()
    for rad, style in (("none", "-"), ("all", "--")):
        br = runs[("reference", rad)].branch
        plot_branch(br, ax=ax, ls=style, color="k" if rad == "none" else "tab:blue",
                    label="rigid walls" if rad == "none" else "radiation on all faces",
                    annotate=False)
    special_legend(ax, [runs[("reference", r)].branch for r in ("none", "all")])
    ax.set_title(f"Fig. 3: curve AB, forced response at V = {VELOCITY} (H = {HARMONICS})")
    return ctx.figure(ax, "fig3.png")


def _fig4(ctx: Context, errors, cfg, runs) -> str:
    """(a) |dF/F| of the reformulations, (b) the signed change by radiation, along curve AB."""
    from contband.plotting import new_axes

    axs = new_axes(figsize=(13, 4.8), ncols=2)
    colours = {"decomposed": "tab:blue", "modal": "tab:green",
               "modal, diagonal damping": "tab:red"}
    ref = "full" if cfg["full"] else "decomposed"
    ax = axs[0]
    for rad, style in (("none", "-"), ("all", "--")):
        s_end = runs[("reference", rad)].branch.points[-1].s
        for k, (_, e, sk) in errors[rad].items():
            if k not in colours:
                continue
            ok = np.isfinite(e)
            # the exact reformulations differ by round-off: points (noise joined by lines
            # reads as a zigzag); the diagonal damping's approximation error is a curve
            exact = k != "modal, diagonal damping"
            ax.plot(sk[ok] / s_end, np.maximum(np.abs(e[ok]), 1e-14),
                    ls="none" if exact else style, marker=("o" if rad == "none" else "s")
                    if exact else ".", ms=4, mfc="none" if exact else None, color=colours[k],
                    label=f"{k}, {'rigid walls' if rad == 'none' else 'radiation'}"
                          + (" (round-off)" if exact else ""))
    ax.set_yscale("log")
    ax.set_xlabel("position along curve AB (arclength, A = 0, B = 1)")
    ax.set_ylabel("|F - F_ref| / F_ref (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, handlelength=4)  # long enough to show the dashes
    ax.set_title(f"Fig. 4: difference from the {ref} model at equal amplitude", fontsize=9)
    ax = axs[1]
    none = runs[("reference", "none")].branch
    s_end = none.points[-1].s
    _, e, sk = errors["all"]["reference, radiation"]
    ok = np.isfinite(e)
    ax.plot(sk[ok] / s_end, e[ok], "k-", marker="o", ms=3,
            label=f"{ref} with radiation against {ref} with rigid walls")
    s_peak, s_fold = parts_of(none)
    ax.axvspan(s_peak / s_end, s_fold / s_end, color="0.85",
               label="overhang between peak and lower fold (rigid walls)")
    ax.axhline(0.0, color="0.5", lw=0.8, label="no change")
    ax.set_xlabel("position along curve AB (arclength, A = 0, B = 1)")
    ax.set_ylabel("(F_radiation - F_rigid) / F_rigid (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("'The boundary damping increases the frequencies': its change at equal "
                 "amplitude", fontsize=9)
    return ctx.figure(axs, "fig4.png")


def _fig5(ctx: Context, rows5, all_modes, ref_lin, runs) -> str:
    from contband.plotting import new_axes, plot_branch, special_legend

    axs = new_axes(figsize=(13, 4.8), ncols=2)
    ax = axs[0]
    marks = {"F_linear": ("o", "linear F"), "F_peak": ("s", "peak F of curve AB"),
             "F_fold_upper": ("^", "upper fold F of curve AB")}
    for sc, style in (("no", "-"), ("yes", "--")):
        rs = [r for r in rows5 if r["static_correction"] == sc]
        for key, (m, name) in marks.items():
            pts = [(r["modes"], max(abs(r["error_" + key]), 1e-14)) for r in rs
                   if np.isfinite(r["error_" + key])]  # a model without a fold has none
            if not pts:
                continue
            ax.loglog(*zip(*pts),
                      style, marker=m, color="k" if sc == "no" else "tab:blue", mfc="none",
                      label=f"{name}, {'without' if sc == 'no' else 'with'} static correction")
    counts = sorted({r["modes"] for r in rows5})
    ax.set_xticks(counts, [str(n) for n in counts])  # the mode counts, not 2 x 10^1
    ax.minorticks_off()
    ax.set_xlabel("fluid modes (lowest of the whole fluid)")
    ax.set_ylabel("|error| against the reference (%)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Fig. 5: error of a truncated mode set, by like quantities", fontsize=9)
    ax = axs[1]
    cmap = __import__("matplotlib").colormaps["viridis"]
    for r in rows5:
        c = cmap(0.9 * counts.index(r["modes"]) / max(1, len(counts) - 1))  # no pale top
        plot_branch(r["run"].branch, ax=ax, color=c, annotate=False,
                    ls="-" if r["static_correction"] == "no" else "--",
                    label=f"{r['modes']} modes, "
                          f"{'without' if r['static_correction'] == 'no' else 'with'} correction")
    plot_branch(runs[("reference", "none")].branch, ax=ax, color="r", lw=2, alpha=0.5,
                label="reference (all modes)", annotate=False)
    special_legend(ax, [r["run"].branch for r in rows5], fontsize=6, ncol=2)
    ax.set_title("Each model's own curve AB (rigid walls): it resonates where its fluid "
                 "puts it", fontsize=9)
    return ctx.figure(axs, "fig5.png")
