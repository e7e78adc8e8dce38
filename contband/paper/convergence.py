r"""Convergence: string elements, fluid mesh levels, harmonics.

* **string elements** (12 ... 96): the linear fundamental in vacuum at V = 0 and 0.5
  (exact 1 and 0.75; at V = 0 the FE value has a closed form, the P1 dispersion
  relation), in air at V = 0, and the backbone at A/L = 0.01: V = 0 (against the
  Kirchhoff-Carrier exact backbone) and V = 0.5 (where finer strings meet the 1:3
  internal resonance below A/L = 0.01, docs/stability.md);
* **fluid mesh** levels 0 ... 3 of F(V = 0) in air, for the graded (default) and the
  paper layout (incompressible added mass, rigid walls, 12 string elements; a half
  model where it is the same mesh); is the default within 1 % of the finest level?
* **harmonics**: one backbone point, A/L = 0.01 at V = 0.5, in vacuum and in air, for
  H = 1 ... 16.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import brentq

import contband as cb
from contband.paper._common import f0_incompressible, fluid_text, settings
from contband.paper.context import Context
from contband.paper.results import Section, Value, markdown_table
from contband.references import kirchhoff_carrier_frequency
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.domain import fluid_size
from contband.systems.fluid.linear_air import linear_frequency

#: F(V = 0) of the converged fluid: two single-edge (exact slit) families extrapolated to
#: the same limit (docs/fluid.md; re-measured by the full mode from the graded levels).
F0_CONVERGED = (0.279, 0.0005)


def p1_string_frequency(n_elements: int) -> float:
    r"""Exact F(V = 0) of mode 1 of the P1 consistent-mass FE string (the discrete sine).

    :math:`\omega h/c = \sqrt{6(1 - \cos\theta)/(2 + \cos\theta)}`, :math:`\theta = \pi h/L`.
    """
    th = math.pi / n_elements
    return math.sqrt(6 * (1 - math.cos(th)) / (2 + math.cos(th))) / th


def extrapolate(h, f) -> tuple[float, float]:
    """Limit and observed rate p from the last three (h, F): F = F_inf + C h^p."""
    (h1, h2, h3), (f1, f2, f3) = np.asarray(h, float)[-3:], np.asarray(f, float)[-3:]
    ratio = (f1 - f2) / (f2 - f3)
    p = brentq(lambda q: (h1**q - h2**q) / (h2**q - h3**q) - ratio, 0.05, 8.0)
    c = (f2 - f3) / (h2**p - h3**p)
    return float(f3 - c * h3**p), float(p)


def fluid_level(layout: str, level: int, slit_edges: str = "doubled") -> tuple[float, int, float]:
    """``(F(V = 0), fluid DOFs of the full model, seconds)`` on one fluid mesh.

    The half model (``y >= 0``) is used where it is the same mesh as the full one (an even
    number of elements across the band: every graded level, even paper levels).
    """
    t0 = time.perf_counter()
    across = (8 * level if layout == "graded" else level) if level else 1
    if slit_edges == "single":
        across *= 2 if layout == "paper" or level == 0 else 1
    half = "yes" if level and across % 2 == 0 else "no"
    band = BandInAir(mesh_level=level, fluid_mesh=layout, slit_edges=slit_edges,
                     half_model=half)
    # the full model's DOFs counted, not built (its mesh is twice the half model's)
    n_full = fluid_size(dict(band.p, half_model="no"))
    return f0_incompressible(band), n_full, time.perf_counter() - t0


def _backbone_at(system, harmonics, amplitude=0.01, max_points=60):
    """F at ``amplitude`` on the backbone from the linear limit, or the first LP/BP met."""
    br = cb.backbone(system, (0.0, 1.01 * amplitude), harmonics=harmonics,
                     report_at=(amplitude,), max_points=max_points)
    first = None
    for p in br.points:
        if p.label in ("LP", "BP") and first is None:
            first = (p.label, p.data["amplitude"], p.data["F"])
        if p.label == "UZ":
            return p.data["F"], first
    return None, first


def _order(errors, elements):
    """Observed orders between successive meshes (h halves)."""
    out = ["–"]
    for (e1, n1), (e2, n2) in zip(zip(errors, elements), zip(errors[1:], elements[1:])):
        out.append(f"{math.log(abs(e1 / e2)) / math.log(n2 / n1):.2f}" if e1 and e2 else "–")
    return out


def _figure(ctx, elements, err_lin, err_bb, levels, h_rows, limit):
    from contband.plotting import new_axes

    axs = new_axes(figsize=(13, 4.2), ncols=3)
    ax = axs[0]
    for label, e in err_lin.items():
        ax.loglog(elements, np.abs(e), "o-", label=label)
    ax.loglog(elements[:len(err_bb)], np.abs(err_bb), "s--",
              label="vacuum V = 0, A/L = 0.01 vs KC")
    ax.loglog(elements, 0.3 * np.asarray(elements, float) ** -2.0, "k:", label="h²")
    ax.set_xticks(elements, [str(n) for n in elements])
    ax.minorticks_off()
    ax.set_xlabel("string elements")
    ax.set_ylabel("|F - F_exact| / F_exact")
    ax.set_title("(a) error against the string elements", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    ax = axs[1]
    names = {("graded", "doubled"): ("bo-", "graded, doubled edges (default)"),
             ("paper", "doubled"): ("rs-", "paper layout, doubled edges"),
             ("graded", "single"): ("g^--", "graded, single edges (exact slit)")}
    for (layout, edges), (style, name) in names.items():
        pts = sorted((lv, f) for (lay, lv, ed), (f, _, _) in levels.items()
                     if lay == layout and ed == edges)
        if pts:
            ax.plot(*zip(*pts), style, label=name)
    if limit is not None:
        ax.axhline(limit[0], color="k", lw=1, ls=":",
                   label=f"Richardson limit of the exact slit, levels 1-3: {limit[0]:.4f} "
                         f"(order {limit[1]:.2f})")
    else:
        ax.axhspan(F0_CONVERGED[0] - F0_CONVERGED[1], F0_CONVERGED[0] + F0_CONVERGED[1],
                   color="0.8", label="converged 0.279 ± 0.0005: the exact slit's limit from "
                                      "above (levels 1-3 and a 79 k DOF family, docs/fluid.md)")
    ax.set_xticks(sorted({lv for _, lv, _ in levels}))
    ax.set_xlabel("fluid mesh level")
    ax.set_ylabel("F(V = 0) in air")
    ax.set_title("(b) F(V = 0) in air against the fluid mesh", fontsize=9)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    ax.grid(True, alpha=0.3)
    ax = axs[2]
    for label, rows in h_rows.items():
        hs = [h for h, _ in rows[:-1]]
        ref = rows[-1][1]
        ax.semilogy(hs, [max(abs(f / ref - 1), 1e-16) for _, f in rows[:-1]], "o-",
                    label=f"{label} (vs H = {rows[-1][0]})")
    ax.set_xticks(sorted({h for rows in h_rows.values() for h, _ in rows[:-1]}))
    ax.set_xlabel("harmonics H")
    ax.set_ylabel("relative change of F(A/L = 0.01)")
    ax.set_title("(c) a backbone point against H (V = 0.5)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return ctx.figure(axs, "convergence.png")


def _plan(ctx: Context) -> dict:
    """The string elements, fluid levels and harmonic counts of this mode."""
    return {
        "elements": ctx.pick((12, 24, 48), (12, 24, 48, 96), (12, 24, 48, 96, 192)),
        "bb_elements": ctx.pick((12, 24), (12, 24, 48), (12, 24, 48, 96)),
        "air_elements": ctx.pick((12, 24), (12, 24, 48), (12, 24, 48, 96)),
        "graded_levels": ctx.pick((0, 1, 2), (0, 1, 2, 3), (0, 1, 2, 3)),
        "single_levels": ctx.pick((1, 2), (1, 2, 3), (1, 2, 3)),
        "paper_levels": ctx.pick((0, 1), (0, 1, 2), (0, 1, 2, 3)),
        "h_vac": ctx.pick((1, 2, 4, 8), (1, 2, 3, 4, 6, 8, 12), (1, 2, 3, 4, 6, 8, 12, 16)),
        "h_air": ctx.pick((1, 2, 4), (1, 2, 4, 8), (1, 2, 4, 8, 12)),
    }


def backbone_case(n_elements: int, velocity: float, harmonics: int, air: bool = False):
    """:func:`_backbone_at` of the vacuum string or (``air``) the band in air (a task)."""
    system = (BandInAir(velocity=velocity, n_elements=n_elements) if air
              else cb.VacuumString(velocity=velocity, n_elements=n_elements))
    return _backbone_at(system, harmonics)


def air_f0_case(n_elements: int) -> float:
    """The incompressible F(V = 0) of the band in air (default fluid mesh)."""
    return f0_incompressible(BandInAir(n_elements=n_elements))


def _cases(plan: dict) -> list[tuple[str, object, dict]]:
    """Every costly case of the section, independent, the finest fluid meshes first."""
    fluid = [(f"fluid {lay} level {lv}, {ed} edges", fluid_level,
              dict(layout=lay, level=lv, slit_edges=ed)) for lay, lv, ed in _levels(plan)]
    fluid.sort(key=lambda c: -(c[2]["level"] + (0.5 if c[2]["layout"] == "paper" else 0)))
    strings = [(f"backbone {ne} el. V = {v}", backbone_case,
                dict(n_elements=ne, velocity=v, harmonics=8))
               for ne in sorted(plan["bb_elements"], reverse=True) for v in (0.0, 0.5)]
    strings += [(f"air F(0) {ne} el.", air_f0_case, dict(n_elements=ne))
                for ne in plan["air_elements"]]
    harm = ([(f"vacuum H = {h}", backbone_case, dict(n_elements=12, velocity=0.5, harmonics=h))
             for h in plan["h_vac"]]
            + [(f"air H = {h}", backbone_case, dict(n_elements=12, velocity=0.5, harmonics=h,
                                                    air=True)) for h in plan["h_air"]])
    return fluid + strings + harm


def _levels(plan: dict) -> list[tuple[str, int, str]]:
    """The fluid meshes: ``(layout, level, slit edges)``."""
    return ([("graded", lv, "doubled") for lv in plan["graded_levels"]]
            + [("paper", lv, "doubled") for lv in plan["paper_levels"]]
            + [("graded", lv, "single") for lv in plan["single_levels"]])


def _strings(plan: dict, done: dict) -> dict:
    """Linear frequencies, the P1 closed form, air F(0) and backbones against the elements."""
    elements, bb_elements = plan["elements"], plan["bb_elements"]
    lin = {0.0: [], 0.5: []}
    for ne in elements:
        for v in lin:
            lin[v].append(linear_frequency(cb.VacuumString(velocity=v, n_elements=ne))[0])
    p1 = [p1_string_frequency(ne) for ne in elements]
    air0 = [done[f"air F(0) {ne} el."] for ne in plan["air_elements"]]
    ea_t0 = cb.VacuumString().axial_stiffness / cb.VacuumString().p["tension"]
    kc = float(kirchhoff_carrier_frequency(0.01, ea_t0))
    bb0 = [done[f"backbone {ne} el. V = 0.0"] for ne in bb_elements]
    bb5 = [done[f"backbone {ne} el. V = 0.5"] for ne in bb_elements]
    err = {"vacuum V = 0": np.array(lin[0.0]) - 1.0,
           "vacuum V = 0.5": np.array(lin[0.5]) / 0.75 - 1.0}
    err_bb = [f / kc - 1.0 for f, _ in bb0]
    return {"lin": lin, "p1": p1, "air0": air0, "kc": kc, "bb0": bb0, "bb5": bb5,
            "err": err, "err_bb": err_bb}


def _string_tables(plan: dict, s: dict) -> list[str]:
    """The string-elements table and its observed orders."""
    elements, bb_elements = plan["elements"], plan["bb_elements"]
    lin, p1, air0, bb0, bb5 = s["lin"], s["p1"], s["air0"], s["bb0"], s["bb5"]
    rows = []
    for i, ne in enumerate(elements):
        r = [ne, f"{lin[0.0][i]:.6f}", f"{abs(lin[0.0][i] - p1[i]):.1e}", f"{lin[0.5][i]:.6f}"]
        r.append(f"{air0[i]:.5f}" if i < len(air0) else "–")
        if i < len(bb0):
            r.append(f"{bb0[i][0]:.5f}")
            f5, first = bb5[i]
            r.append(f"{f5:.5f}" if f5 is not None and first is None else
                     (f"{f5:.5f} (after {first[0]} at A/L = {first[1]:.4f})" if f5 is not None
                      else f"none: {first[0]} at A/L = {first[1]:.4f}, F = {first[2]:.4f}"
                      if first else "not reached"))
        else:
            r += ["–", "–"]
        rows.append(r)
    err = s["err"]
    return [
        "String elements (vacuum linear: exact 1 and 0.75; 'P1 gap': |FE - closed-form P1 "
        "dispersion| at V = 0; air: graded fluid L1, incompressible; backbones H = 8, "
        f"Kirchhoff-Carrier exact at V = 0: {s['kc']:.5f}):\n\n" + markdown_table(
            ["string elements", "F(V = 0)", "P1 gap", "F(V = 0.5)", "air F(V = 0)",
             "F(V = 0, A/L = 0.01)", "F(V = 0.5, A/L = 0.01)"], rows),
        "Observed orders (errors against the exact values):\n\n" + markdown_table(
            ["string elements", "V = 0", "V = 0.5", "V = 0, A/L = 0.01 vs KC"],
            [list(r) for r in zip(elements, _order(err["vacuum V = 0"], elements),
                                  _order(err["vacuum V = 0.5"], elements),
                                  _order(s["err_bb"], bb_elements)
                                  + ["–"] * (len(elements) - len(bb_elements)))]),
    ]


def _fluid(plan: dict, done: dict) -> dict:
    """F(V = 0) in air on every fluid mesh, the default against the finest, the limit."""
    graded_levels, single_levels = plan["graded_levels"], plan["single_levels"]
    levels = {(lay, lv, ed): done[f"fluid {lay} level {lv}, {ed} edges"]
              for lay, lv, ed in _levels(plan)}
    finest = max(graded_levels)
    f_def, f_fin = levels["graded", 1, "doubled"][0], levels["graded", finest, "doubled"][0]
    comp = linear_frequency(BandInAir())[0]
    single = [levels["graded", lv, "single"][0] for lv in single_levels]
    limit = None
    if len(single) >= 3:
        try:
            limit = extrapolate([1.0 / lv for lv in single_levels], single)
        except ValueError:  # not in the asymptotic range
            limit = None
    conv = limit[0] if limit else F0_CONVERGED[0]
    conv_text = (f"the Richardson limit {conv:.4f} of the exact-slit levels "
                 f"{', '.join(map(str, single_levels))} (order {limit[1]:.2f})" if limit
                 else f"the converged {F0_CONVERGED[0]} ± {F0_CONVERGED[1]} (full run)")
    return {"levels": levels, "finest": finest, "f_def": f_def, "f_fin": f_fin,
            "within": abs(f_def / f_fin - 1), "comp": comp, "single": single,
            "limit": limit, "conv": conv, "conv_text": conv_text}


def _fluid_table(sec: Section, plan: dict, fl: dict) -> list[str]:
    """The fluid-mesh table, its value ``F0_air_default_vs_finest`` and the bracket text."""
    levels, finest, conv, limit = fl["levels"], fl["finest"], fl["conv"], fl["limit"]
    f_def, f_fin, single = fl["f_def"], fl["f_fin"], fl["single"]
    rows = [[lay, lv, ed, n, f"{f:.5f}", f"{100 * (f / f_fin - 1):+.2f} %",
             f"{100 * (f / conv - 1):+.2f} %", f"{s_:.1f}"]
            for (lay, lv, ed), (f, n, s_) in levels.items()]
    extra = []
    if limit:
        sec.data["single_edge_extrapolated"] = limit
        d = levels["graded", finest, "doubled"][0]
        extra = [f"The two graded families bracket the limit: the exact slit converges from "
                 f"above ({single[-1]:.5f} at level {plan['single_levels'][-1]}), the doubled "
                 f"edges from below at their finest level ({d:.5f}); Richardson on the exact "
                 f"slit gives {limit[0]:.5f} with the observed order {limit[1]:.2f}."]
    sec.tables.append(
        "F(V = 0) in air against the fluid mesh (incompressible added mass, rigid walls, 12 "
        "string elements; level 0 is the same coarse mesh for both layouts; vs the finest "
        f"graded level {finest} and vs {fl['conv_text']}):\n\n" + markdown_table(
            ["layout", "level", "slit edges", "fluid DOFs", "F(V = 0)",
             f"vs graded L{finest}", f"vs {conv:.4f}", "s"], rows))
    sec.values["F0_air_default_vs_finest"] = Value(
        f_def / f_fin - 1.0, settings(12, f"graded level 1 vs level {finest}, incompressible"),
        f"the default mesh is {'within' if fl['within'] < 0.01 else 'NOT within'} 1 % of the "
        f"finest level ({f_def:.5f} vs {f_fin:.5f}); the compressible coupled mode on level 1 "
        f"is {fl['comp']:.5f}", text=f"{100 * (f_def / f_fin - 1):+.2f} %")
    return extra


def _harmonics(plan: dict, done: dict) -> tuple[dict, BandInAir]:
    """F at A/L = 0.01, V = 0.5 (12 el.) against H: ``{"vacuum": [(H, F)], "air": [...]}``."""
    h_rows = {"vacuum": [(h, done[f"vacuum H = {h}"][0]) for h in plan["h_vac"]],
              "air": [(h, done[f"air H = {h}"][0]) for h in plan["h_air"]]}
    return h_rows, BandInAir(velocity=0.5)


def _harmonics_table(h_rows: dict, air_band) -> str:
    """F against H, each against the largest H."""
    rows = []
    for label, rs in h_rows.items():
        ref = rs[-1][1]
        rows += [[label, h, f"{f:.7f}", f"{f / ref - 1:+.1e}" if h != rs[-1][0] else "ref"]
                 for h, f in rs]
    return ("Harmonics: F at A/L = 0.01, V = 0.5, 12 string elements (air: "
            f"{fluid_text(air_band)}), against the largest H:\n\n"
            + markdown_table(["model", "H", "F", "vs largest H"], rows))


def _text(plan: dict, s: dict, fl: dict, h_rows: dict) -> list[str]:
    """The section's paragraphs: string, fluid, harmonics."""
    elements, bb_elements = plan["elements"], plan["bb_elements"]
    lin, bb0, kc = s["lin"], s["bb0"], s["kc"]
    f_def, f_fin, finest, conv = fl["f_def"], fl["f_fin"], fl["finest"], fl["conv"]
    orders = _order(s["err"]["vacuum V = 0"], elements)
    return [
        "String: the linear fundamental converges at O(h²) (observed orders "
        f"{', '.join(orders[1:])} at V = 0), and at V = 0 the FE value is the closed-form P1 "
        "dispersion relation to "
        f"{max(abs(a - b) for a, b in zip(lin[0.0], s['p1'])):.0e}. The V = 0 backbone at "
        f"A/L = 0.01 converges to the Kirchhoff-Carrier value {kc:.5f} (12 el.: "
        f"{bb0[0][0]:.5f}, {bb_elements[-1]} el.: {bb0[-1][0]:.5f}; the FE model keeps the "
        "longitudinal inertia that Kirchhoff-Carrier averages out). At V = 0.5 the backbone "
        "at A/L = 0.01 exists on coarse strings only: finer ones meet the 1:3 internal "
        "resonance below it (its amplitude falls like h, docs/stability.md).",
        f"Fluid: the default graded level 1 gives F(V = 0) = {f_def:.5f}, "
        f"{100 * (f_def / f_fin - 1):+.2f} % from the finest graded level {finest} "
        f"({f_fin:.5f}): {'within' if fl['within'] < 0.01 else 'NOT within'} the 1 % required, "
        f"and {100 * (f_def / conv - 1):+.2f} % from {fl['conv_text']}. The paper layout does "
        "not converge monotonically: its level 1 is "
        f"{100 * (fl['levels']['paper', 1, 'doubled'][0] / conv - 1):+.1f} % off, its other "
        "levels agree with each other through a cancellation of the slit-edge errors. The "
        f"compressible coupled mode on level 1 ({fl['comp']:.5f}) differs from the "
        f"incompressible value by {abs(fl['comp'] / f_def - 1):.0e}.",
        "Harmonics: at V = 0.5, A/L = 0.01 the backbone point changes by "
        + ", ".join(f"{label} {abs(rs[-2][1] / rs[-1][1] - 1):.0e}" for label, rs in
                    h_rows.items())
        + " between the two largest H.",
    ]


def run(ctx: Context) -> Section:
    """Tables and a figure of the convergence in string elements, fluid level and H."""
    t0 = time.perf_counter()
    sec = Section("convergence", "Convergence: string elements, fluid mesh, harmonics")
    plan = _plan(ctx)
    ctx.log(f"convergence: string elements {plan['elements']} (backbones at A/L = 0.01, H = 8"
            f": {plan['bb_elements']}); fluid meshes; harmonics {plan['h_vac']} (vacuum), "
            f"{plan['h_air']} (air) at V = 0.5, A/L = 0.01")
    done = ctx.map("convergence", _cases(plan))
    s = _strings(plan, done)
    sec.tables += _string_tables(plan, s)
    fl = _fluid(plan, done)
    extra = _fluid_table(sec, plan, fl)
    h_rows, air_band = _harmonics(plan, done)
    sec.tables.append(_harmonics_table(h_rows, air_band))
    sec.text += _text(plan, s, fl, h_rows) + extra
    sec.figures.append((_figure(ctx, plan["elements"], s["err"], s["err_bb"], fl["levels"],
                                h_rows, fl["limit"]),
                        "Convergence: (a) relative error against the string elements, (b) "
                        "F(V = 0) in air against the fluid mesh level, (c) the change of a "
                        "backbone point with H"))
    sec.data.update(levels={f"{k[0]}_L{k[1]}" + ("_single" if k[2] == "single" else ""): v[0]
                            for k, v in fl["levels"].items()},
                    elements=list(plan["elements"]), F_linear=s["lin"],
                    backbone_V0=[f for f, _ in s["bb0"]])
    sec.seconds = time.perf_counter() - t0
    ctx.log(f"convergence: done in {sec.seconds:.1f} s")
    return sec
