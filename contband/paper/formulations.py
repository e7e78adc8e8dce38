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
  timed on the first points of the curve and extrapolated per residual evaluation (one
  set of sparse LUs per new frequency) to the whole curve's count; wall and CPU times of
  this process.
"""

from __future__ import annotations

import time

import numpy as np

from contband.paper._common import fluid_text, settings
from contband.paper.context import Context
from contband.paper.formulations_curves import (  # noqa: F401 (the names of the curves)
    DAMPING,
    F_RANGE,
    FIG4,
    FORCE,
    HARMONICS,
    SETTINGS,
    SOLVERS,
    VELOCITY,
    Run,
    _direct,
    _monotone,
    _trace_all,
    _worst,
    crossings,
    curve_ab,
    curve_task,
    features,
    frequency_error,
    linear_f,
    parts_of,
    radiation_at_equal_amplitude,
    radiation_linear,
    truncated,
)
from contband.paper.results import Section, Value, markdown_table
from contband.systems.fluid import band as band_module
from contband.systems.fluid.band import BandInAir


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
                    reference_linear=ref_lin,
                    direct={k: direct[k] for k in ("points", "total_points", "evaluations",
                                                   "total_evaluations", "cpu_total")},
                    direct_cpu=direct["run"].cpu,
                    reduced_same_evaluations=(direct["reduced_same_points"].branch.settings[
                        "counters"]["n_residual"] if direct["extrapolated"] else None))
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
    how = (f"measured on its first {direct['points']} points ({direct['evaluations']} "
           f"residual evaluations) and extrapolated to the curve's "
           f"{direct['total_evaluations']}" if direct["extrapolated"] else "the whole curve")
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
            f"{d['points']} points, {d['run'].cpu / max(1, d['evaluations']):.3g} s per "
            f"residual evaluation, times the curve's {d['total_evaluations']}; the reduced "
            f"basis {same.cpu:.3g} s on the same points)" if d["extrapolated"]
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
    how = ("extrapolated per residual evaluation from the first points" if d["extrapolated"]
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
            + (" (extrapolated per residual evaluation)" if d["extrapolated"] else "")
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
