"""Curves AB of [KL09] §4.2 and how they are compared (the formulations section's work).

The models of Figs. 3-5 and Table 1 (:data:`SETTINGS`, :data:`FIG4`, :data:`SOLVERS`),
the traced curves (:func:`curve_ab`, run in parallel by :func:`curve_task`), their
crossings of common amplitude levels (:func:`crossings`), their features and the
radiation's change at equal amplitude. :mod:`contband.paper.formulations` reports them
and re-exports these names.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from contband._core import scope
from contband._core.errors import ContbandError
from contband.analyses.response import forced_response
from contband.paper.context import Context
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
            "block Schur complement per harmonic and symmetry class (the pressure blocks "
            "H - (k omega)^2 L through one eigendecomposition per class of the loaded "
            "quarter of the fluid)",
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
    # --full times the direct condensation on 30 points, not the whole curve: traced all
    # the way (107 points) it took 841 s CPU of a 30-minute run, and 30 points extrapolated
    # per residual evaluation predict it to 2.5 % (820 s; per point: 358 s)
    "full": dict(level=1, full=("none", "all"), modes=(10, 50, 200, 600), n_levels=24,
                 direct_points=30),
}


@dataclass
class Run:
    """One traced curve AB with its times (wall and CPU of this process, seconds)."""

    branch: object
    wall: float
    cpu: float
    setup: float = 0.0  # the fluid modal analysis (modal), timed apart


def _system(level: int, **parameters) -> BandInAir:
    return BandInAir(velocity=VELOCITY, force=FORCE, damping=DAMPING, mesh_level=level,
                     fluid_mesh="paper", **parameters)


def curve_ab(level: int, name: str, amplitudes=(), scale: float = 1.0,
             max_points: int | None = None, **parameters) -> Run:
    """Trace curve AB over ``F_RANGE`` times ``scale``.

    The fluid modes are cleared first and the curve runs in a run of its own
    (:mod:`contband._core.scope`), so that the time includes building the reduced bases
    (decomposed) or the modal analysis (modal, timed apart as in Table 1).
    """
    band_module._modes.cache_clear()
    with scope.run(fresh=True):
        return _curve_ab(level, name, amplitudes, scale, max_points, **parameters)


def _curve_ab(level, name, amplitudes, scale, max_points, **parameters) -> Run:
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
    it) and extrapolated to the whole curve (``None``: traced all the way) by residual
    evaluations, not by points: its cost is one set of sparse LUs per new frequency, that is
    per residual evaluation, and the whole curve with the reduced basis takes the same
    corrector steps (the two solvers agree to 1e-11 %), so the reduced basis's count of
    residual evaluations is the direct solver's. Per point would miss that the folds take
    several times the evaluations of the first points.
    """
    n = cfg["direct_points"]
    d = runs["direct"]
    whole = (runs.get(("decomposed", "none")) or runs[("reference", "none")]).branch
    evaluations = whole.settings["counters"]["n_residual"]
    sample = d.branch.settings["counters"]["n_residual"]
    out = {"run": d, "points": len(d.branch), "total_points": len(whole),
           "evaluations": sample, "total_evaluations": evaluations,
           "cpu_total": d.cpu if n is None else d.cpu / max(1, sample) * evaluations,
           "extrapolated": n is not None}
    if n is not None:
        out["reduced_same_points"] = runs["reduced_same_points"]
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
