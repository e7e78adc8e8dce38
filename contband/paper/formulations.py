"""[KL09] §4.2: curve AB (Fig. 3), cost (Table 1) and differences (Figs. 4-5) of the formulations.

Curve AB is the forced response of the band in air at V = 0.5 near its fundamental,
8 harmonics, a mid-span point force, on the paper's fluid mesh layout
(``fluid_mesh="paper"``: 2872 fluid DOFs at level 1 against the paper's 2860). The paper
gives neither the force nor a structural damping; we use 0.5 N and a mass-proportional
damping of 0.5 N s/m² (without damping the closed air box is lossless and the curve is
unbounded), which puts the peak near A/L = 0.01 as in the paper's Fig. 3.

The models are compared at exactly the same amplitudes: every curve locates its
crossings of common amplitude levels (``report_amplitude``, points labelled ``UA``), and
the k-th crossing of a level is compared with the k-th crossing on the reference curve --
no interpolation. The reference is the full model where it is run; otherwise the
decomposed model, which is the same model condensed exactly (the pressures of a linear
fluid eliminated per harmonic), as the rows without radiation show to round-off.
"""

from __future__ import annotations

import time

import numpy as np

from contband.analyses.response import forced_response
from contband.paper._common import fluid_text, settings
from contband.paper.context import Context
from contband.paper.results import Section, Value, markdown_table
from contband.systems.fluid import band as band_module
from contband.systems.fluid.band import BandInAir

VELOCITY, FORCE, DAMPING, HARMONICS = 0.5, 0.5, 0.5, 8
F_RANGE = (0.22, 0.31)
#: Fig. 4 models: name -> BandInAir parameters ("diagonal damping" is [KL09] Eq. 23).
FIG4 = {"decomposed": {"formulation": "decomposed"},
        "modal": {"formulation": "modal"},
        "modal, diagonal damping": {"formulation": "modal", "modal_damping": "diagonal"}}
#: Resolution per mode: fluid level, radiations run with the full model, Fig. 5 mode
#: counts, amplitude levels compared.
SETTINGS = {
    "quick": dict(level=0, full=(), modes=(10, 50), n_levels=8),
    "default": dict(level=1, full=("none",), modes=(10, 50, 200, 600), n_levels=16),
    "full": dict(level=1, full=("none", "all"), modes=(10, 50, 200, 600), n_levels=24),
}


def curve_ab(level: int, name: str, amplitudes=(), **parameters):
    """Trace curve AB; returns ``(branch, solve_seconds, modal_seconds)``.

    The fluid caches are cleared first, so that the time includes building the reduced
    bases (decomposed) or the modal analysis (modal), as in the paper's Table 1.
    """
    for cached in (band_module._modes, band_module._basis, band_module._modal_basis):
        cached.cache_clear()
    t0 = time.perf_counter()
    system = BandInAir(velocity=VELOCITY, force=FORCE, damping=DAMPING, mesh_level=level,
                       fluid_mesh="paper", **parameters)
    if parameters.get("formulation") == "modal":  # the fluid modal analysis, timed apart
        band_module._modes(system._key, int(system.p["n_modes"]))
    t1 = time.perf_counter()
    w = (F_RANGE[0] * system.omega_l0, F_RANGE[1] * system.omega_l0)
    branch = forced_response(system, w, harmonics=HARMONICS, name=name,
                             report_amplitude=amplitudes)
    t2 = time.perf_counter()
    branch.settings["seconds"] = t2 - t1
    return branch, t2 - t1, t1 - t0


def crossings(branch, levels) -> dict[tuple[int, int], tuple[float, float]]:
    """``{(level index, k): (A/L, F)}`` of the k-th crossing of each amplitude level."""
    out, seen = {}, {}
    for _, p in branch.special("UA"):
        a = float(p.data["amplitude"])
        i = int(np.argmin(np.abs(np.asarray(levels) - a)))
        k = seen.get(i, 0)
        seen[i] = k + 1
        out[(i, k)] = (a, float(p.data["F"]))
    return out


def frequency_error(ref, other, levels) -> tuple[np.ndarray, np.ndarray]:
    """``(A/L, 100 (F - F_ref)/F_ref)`` at the reference's crossings (NaN where missing)."""
    r, o = crossings(ref, levels), crossings(other, levels)
    keys = sorted(r, key=lambda k: (r[k][1]))  # along the curve in F
    amp = np.array([r[k][0] for k in keys])
    err = np.array([100.0 * (o[k][1] - r[k][1]) / r[k][1] if k in o else np.nan
                    for k in keys])
    return amp, err


def _worst(err: np.ndarray) -> float:
    return float(np.nanmax(np.abs(err))) if np.isfinite(err).any() else float("nan")


def run(ctx: Context) -> Section:
    """Table 1 and Figs. 3-5 at this run's resolution."""
    cfg = SETTINGS[ctx.mode]
    level = cfg["level"]
    sec = Section("formulations", "Curve AB, Table 1 and Figs. 3-5: the three fluid "
                                  "formulations (§4.2)")
    t_start = time.perf_counter()
    rows, errors, refs = [], {"none": {}, "all": {}}, {}
    times: dict[tuple[str, str], tuple[float, float]] = {}
    for rad in ("none", "all"):
        ctx.log(f"formulations: curve AB, radiation {rad}, fluid level {level}")
        probe, _, _ = curve_ab(level, "probe", radiation=rad)
        amp = probe.column("amplitude")
        levels = np.geomspace(1.05 * amp.min(), 0.98 * amp.max(), cfg["n_levels"])
        ref_form = "full" if rad in cfg["full"] else "decomposed"
        ref, t_ref, _ = curve_ab(level, f"AB_{ref_form}_{rad}", levels, radiation=rad,
                                 formulation=ref_form)
        refs[rad] = ref
        times[(ref_form, rad)] = (t_ref, 0.0)
        rows.append([ref_form, rad, len(ref), round(t_ref, 2), "-", "reference"])
        sec.branches.append(ref)
        models = {k: v for k, v in FIG4.items() if k != ref_form}
        if rad == "none":
            models.pop("modal, diagonal damping")  # no damping matrix to approximate
            for m in cfg["modes"]:
                for sc in ("yes", "no"):
                    models[f"modal, {m} modes, static correction {sc}"] = {
                        "formulation": "modal", "n_modes": m, "static_correction": sc}
        for label, p in models.items():
            ctx.log(f"formulations: {label}, radiation {rad}")
            name = f"AB_{label}_{rad}".replace(", ", "_").replace(" ", "_")
            br, t, t_modal = curve_ab(level, name, levels, radiation=rad, **p)
            sec.branches.append(br)
            errors[rad][label] = frequency_error(ref, br, levels)
            if label in FIG4:
                times[(label, rad)] = (t, t_modal)
                rows.append([label, rad, len(br), round(t, 2),
                             round(t_modal, 2) if p.get("formulation") == "modal" else "-",
                             f"{_worst(errors[rad][label][1]):.2e}"])
    system = BandInAir(mesh_level=level, fluid_mesh="paper")
    n_fluid, n_s = system.n_fluid, system.string.n_dof
    where = settings(system.p["n_elements"], fluid_text(system), HARMONICS)
    where_all = settings(system.p["n_elements"],
                         fluid_text(system.with_params(radiation="all")), HARMONICS)
    sec.values["n_fluid"] = Value(n_fluid, where,
                                  "the paper's layout; its 2860 probably counts the slit "
                                  "edges once" if level == 1 else "coarse level of --quick")
    sec.values["n_structure"] = Value(n_s, where, "w and u at 11 interior nodes")
    sec.values["n_unknowns"] = Value((n_fluid + n_s) * (2 * HARMONICS + 1), where,
                                     "(fluid + structure DOFs) x (2H + 1)")
    note_t = "wall time, this machine (2 cores); paper: cpu time in Matlab on 16 cores"
    if ("full", "none") in times:
        sec.values["t_full"] = Value(times[("full", "none")][0], where,
                                     note_t + "; the pressures are eliminated per harmonic "
                                     "by a sparse LU, so our full model is far cheaper")
    else:
        sec.values["t_full"] = Value(None, where, "the full model is run only without "
                                     "--quick (the decomposed model equals it exactly)")
    sec.values["t_decomposed"] = Value(times[("decomposed", "none")][0],
                                       where, note_t)
    sec.values["t_modal"] = Value(times[("modal", "none")][0], where,
                                  note_t + "; all fluid modes of the loaded class")
    sec.values["t_modal_analysis"] = Value(times[("modal", "none")][1], where,
                                           "dense eigenproblem of one symmetry class")
    if ("full", "none") in times:
        t_full = times[("full", "none")][0]
        for key, form in (("speedup_decomposed", "decomposed"), ("speedup_modal", "modal")):
            sec.values[key] = Value(times[(form, "none")][0] / t_full, where,
                                    "ratio of our times; our full model is not the "
                                    "paper's brute-force one, so the ratios are smaller")
    fig4 = [k for k in FIG4 if k in errors["all"]]
    worst = max(_worst(errors["all"][k][1]) for k in fig4)
    ref_all = "full" if "all" in cfg["full"] else "decomposed"
    sec.values["fig4_max_error"] = Value(
        worst, where_all + f"; reference {ref_all}",
        "only the paper's diagonal modal damping (Eq. 23) approximates; decomposed and "
        "all-modes modal are exact reformulations")
    exact = [k for k in ("decomposed", "modal") if k in errors["none"]]
    sec.values["fig4_error_no_radiation"] = Value(
        max(_worst(errors["none"][k][1]) for k in exact), where,
        "round-off and the continuation's tolerance: the condensation is exact")
    trunc = [[m] + [f"{_worst(errors['none'][f'modal, {m} modes, static correction {sc}'][1]):.2e}"
                    for sc in ("yes", "no")] for m in cfg["modes"]]
    n_class = band_module._modes(system._key, 0)[0].size
    lowest = min(float(r[2]) for r in trunc)
    sec.values["fig5_all_modes"] = Value(
        None, where,
        f"without the static correction the error stays above {lowest:.2g} % up to "
        f"{cfg['modes'][-1]} modes: the paper's statement holds for the plain modal sum; "
        f"with the correction {cfg['modes'][0]} modes suffice",
        text=f"{cfg['modes'][0]} modes: {trunc[0][2]} % without, {trunc[0][1]} % with the "
             f"static correction")
    sec.tables.append(markdown_table(
        ["model", "radiation", "points", "solve [s]", "modal analysis [s]",
         "max abs dF/F vs reference [%]"], rows))
    sec.tables.append(markdown_table(
        ["Table 1", "[KL09] cpu time [s]", "ours [s]"],
        [["full", 86873, _fmt(times.get(("full", "none"), (None,))[0])],
         ["decomposed", 862, _fmt(times[("decomposed", "none")][0])],
         ["decomposed + mode superposition", 84, _fmt(times[("modal", "none")][0])],
         ["fluid modal analysis", 294, _fmt(times[("modal", "none")][1])]]))
    sec.tables.append(markdown_table(
        ["fluid modes (Fig. 5)", "max abs dF/F [%] with static correction", "without"], trunc))
    sec.text.append(
        f"Curve AB: band in air, V = {VELOCITY}, H = {HARMONICS}, force {FORCE} N at mid-span, "
        f"mass-proportional damping {DAMPING} N s/m² (the paper gives neither), F = "
        f"{F_RANGE[0]} ... {F_RANGE[1]}, fluid_mesh=paper level {level} ({n_fluid} fluid "
        f"DOFs). Differences are taken at the located crossings of {cfg['n_levels']} "
        f"amplitude levels, without interpolation. The modal model uses all {n_class} fluid "
        f"modes of the symmetry class the band loads (a truncated set: the lowest of the "
        f"whole fluid, the paper's count).")
    sec.data.update(errors=errors)
    sec.figures.append((_fig3(ctx, refs), "Fig. 3: curve AB, A/L against F, without and "
                                          "with radiation damping"))
    sec.figures.append((_fig_errors(ctx, errors, "all", fig4, "fig4.png"),
                        "Fig. 4: frequency difference from the reference along curve AB, "
                        "radiation on all faces"))
    sec.figures.append((_fig_errors(ctx, errors, "none",
                                    [k for k in errors["none"] if "modes" in k], "fig5.png"),
                        "Fig. 5: truncated fluid mode sets, with and without the static "
                        "correction (no radiation)"))
    sec.seconds = time.perf_counter() - t_start
    return sec


def _fmt(t) -> str:
    return "not run" if t is None else f"{t:.3g}"


def _fig3(ctx: Context, refs) -> str:
    from contband.plotting import new_axes, plot_branch

    ax = new_axes()
    for rad, br in refs.items():
        plot_branch(br, ax=ax, label=f"radiation {rad}")
    ax.legend(fontsize=8)
    ax.set_title(f"curve AB, V = {VELOCITY}, H = {HARMONICS} (Fig. 3)")
    return ctx.figure(ax, "fig3.png")


def _fig_errors(ctx: Context, errors, rad: str, labels, name: str) -> str:
    from contband.plotting import new_axes

    ax = new_axes()
    for k in labels:
        a, e = errors[rad][k]
        ok = np.isfinite(e)
        ax.plot(a[ok], np.abs(e[ok]) + 1e-16, "o-", ms=3, label=k)
    ax.set_yscale("log")
    ax.set_xlabel("A/L")
    ax.set_ylabel("|F - F_ref| / F_ref [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{name.removesuffix('.png').capitalize()}: radiation {rad}")
    return ctx.figure(ax, name)
