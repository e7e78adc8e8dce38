r"""[KL09] §4.3 at V = 1.4, A/L = 0.01: free vibration above the critical speed.

The paper: F = 0.51 in vacuum and F = 0.127 in air. docs/supercritical.md has the
physics; in short:

* **vacuum**: the HB backbone from the linear limit (12 elements: F(0) = 1.009, exact
  0.96) passes A/L = 0.01 on the rotating-wave (single travelling mode, constant
  tension) family; :func:`~contband.analyses.supercritical.rotating_wave` gives that family
  without continuation and converges in the string elements;
* **air**: no linear fundamental exists at V = 1.4 on a 12-element string (lost to FE
  flutter at V = 1.054); the branch is started at A/L = 0.01 from the rotating-wave
  estimate (the linear air mode at the tension raised by the amplitude) and traced both
  ways (:func:`~contband.analyses.supercritical.supercritical_backbone`). Its *first*
  family (the rotating wave, H-converged) ends at A/L ~ 0.017 where F -> 0; after that
  fold a *return* family passes A/L = 0.01 again, with an oscillating tension and a
  strong third harmonic, and is not H-converged.

"Ours" in air is the first family: it is H-converged, string-converges (rotating wave),
and is reached by three independent routes. The return family is tabulated beside it.
"""

from __future__ import annotations

import time

import numpy as np

import contband as cb
from contband._core.errors import ContbandError
from contband.analyses.supercritical import (
    air_density_homotopy,
    rotating_wave,
    rotating_wave_branch,
    supercritical_backbone,
)
from contband.paper._common import fluid_text, settings
from contband.paper.context import Context
from contband.paper.results import Section, Value, markdown_table
from contband.systems.fluid.band import BandInAir

VELOCITY = 1.4
#: [KL09]'s amplitudes at V = 1.4: Fig. 9(d)'s lower one and §4.3's A/L = 0.01.
REPORT = (0.0078, 0.01)


def families(branch) -> dict:
    """F at the located amplitudes on the first and on the return family of a branch.

    The first family (the rotating wave) runs up to the largest amplitude, the return
    family after it.

    ``{"first": {"0.0100": {"F", "amplitude_span", "epsilon2"}, ...}, "return": {...},
    "top": {"amplitude", "F", "label"}}``; the start point (arclength 0) counts as a
    first-family value where no UZ was located there.
    """
    pts = branch.points
    amp = np.array([p.data["amplitude"] for p in pts])
    top = int(np.argmax(amp))
    out: dict = {"first": {}, "return": {}}
    for i, p in enumerate(pts):
        if p.label != "UZ":
            continue
        fam = "first" if i < top else "return"
        out[fam].setdefault(f"{p.data['amplitude']:.4f}", {
            "F": p.data["F"], "amplitude_span": p.data.get("amplitude_span"),
            "epsilon2": p.data["epsilon2"]})
    out["top"] = {"amplitude": float(amp[top]), "F": float(pts[top].data["F"]),
                  "label": pts[top].label}
    start = min(pts, key=lambda p: abs(p.s))
    out["first"].setdefault(f"{start.data['amplitude']:.4f}", {
        "F": start.data["F"], "amplitude_span": start.data.get("amplitude_span"),
        "epsilon2": start.data["epsilon2"]})
    return out


def vacuum_backbone(n_elements: int, harmonics: int, max_points: int = 300):
    """``(branch, row)``: the vacuum HB backbone from the linear limit up to A/L = 0.0101.

    ``row``: ``F`` (amplitude key -> F at the located amplitudes), ``first_singular``
    (the first BP or LP met, or None), ``F0`` (the linear limit).
    """
    br = cb.backbone(cb.VacuumString(velocity=VELOCITY, n_elements=n_elements),
                     (0.0, 0.0101), harmonics=harmonics, report_at=REPORT,
                     max_points=max_points)
    br.name = f"vacuum_V1.4_{n_elements}el_H{harmonics}"
    uz, first = {}, None
    for p in br.points:
        if p.label == "UZ":
            uz.setdefault(f"{p.data['amplitude']:.4f}", p.data["F"])
        if p.label in ("BP", "LP") and first is None:
            first = (p.label, p.data["amplitude"], p.data["F"])
    return br, {"n_elements": n_elements, "harmonics": harmonics, "F": uz,
                "first_singular": first, "F0": br.points[0].data["F"],
                "status": br.status.name}


def air_backbone(n_elements: int, harmonics: int, level: int, layout: str,
                 amplitude=(0.007, 0.03), max_points: int = 150):
    """``(branch, row)``: the HB backbone in air started from the rotating wave at 0.01."""
    band = BandInAir(velocity=VELOCITY, n_elements=n_elements, mesh_level=level,
                     fluid_mesh=layout)
    t0 = time.perf_counter()
    bb, info = supercritical_backbone(band, amplitude, start_amplitude=0.01,
                                      harmonics=harmonics, max_points=max_points,
                                      report_at=REPORT)
    bb.name = f"air_V1.4_{n_elements}el_H{harmonics}_{layout}_L{level}"
    row = {"n_elements": n_elements, "harmonics": harmonics, "mesh_level": level,
           "fluid_mesh": layout, "fluid": fluid_text(band), "amplitude_range": amplitude,
           "estimate": info["rotating_wave"]["F"], "points": len(bb),
           "ends": bb.settings["ends"], "seconds": time.perf_counter() - t0, **families(bb)}
    return bb, row


def _f(row, family, a="0.0100"):
    v = row[family].get(a)
    return None if v is None else float(v["F"])


def _fmt(x, digits=4):
    return "–" if x is None else f"{x:.{digits}f}"


def _figure(ctx, vac_branch, air_branch, rw_curves):
    from contband.plotting import new_axes

    ax = new_axes(figsize=(7, 5))
    for (label, style), (f, a) in rw_curves.items():
        ax.plot(f, a, style, lw=1, label=label)
    ax.plot(vac_branch.column("F"), vac_branch.column("amplitude"), "k.-", ms=3,
            label="vacuum HB, 12 el., H = 8")
    amp, f = air_branch.column("amplitude"), air_branch.column("F")
    top = int(np.argmax(amp))
    ax.plot(f[:top + 1], amp[:top + 1], "b.-", ms=3, label="air HB, first family (12 el.)")
    ax.plot(f[top:], amp[top:], "c.-", ms=3, label="air HB, return family (12 el.)")
    ax.plot([0.51], [0.01], "k^", ms=9, mfc="none", label="[KL09] vacuum 0.51")
    ax.plot([0.127], [0.01], "rs", ms=9, mfc="none", label="[KL09] air 0.127")
    ax.axhline(0.01, color="0.6", lw=0.5, label="A/L = 0.01 (the paper's amplitude)")
    ax.set_xlabel("F = ω/ω_l0")
    ax.set_ylabel("A/L (mid-span)")
    ax.set_xlim(0, 1.05)
    ax.set_ylim(0, 0.018)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("V = 1.4: backbones in vacuum and in air", fontsize=10)
    return ctx.figure(ax, "supercritical_V14.png")


def _plan(ctx: Context) -> dict:
    """The cases of this mode: vacuum HB (elements, H), rotating waves, air HB."""
    near = (0.0095, 0.0175)  # the rotating-wave family at 0.01, its top and the return
    return {
        "vac": ctx.pick([(12, 8), (12, 4)], [(12, 4), (12, 8), (12, 12), (24, 8), (48, 8)],
                        [(12, 4), (12, 8), (12, 12), (24, 8), (24, 12), (48, 8), (48, 12),
                         (96, 8)]),
        "rw_vac": ctx.pick((12, 24), (12, 24, 48, 96), (12, 24, 48, 96, 192)),
        "rw_air": ctx.pick([(12, "graded")], [(12, "graded"), (24, "graded"), (48, "graded"),
                                              (12, "paper")],
                           [(n, lay) for lay in ("graded", "paper") for n in (12, 24, 48, 96)]),
        "air": ctx.pick(
            [(12, 8, 1, "graded", near)],
            [(12, 8, 1, "graded", (0.007, 0.03)), (12, 4, 1, "graded", near),
             (12, 12, 1, "graded", near), (12, 8, 1, "paper", near)],
            [(12, 8, 1, "graded", (0.007, 0.03)), (12, 4, 1, "graded", near),
             (12, 12, 1, "graded", near), (12, 16, 1, "graded", near),
             (12, 8, 1, "paper", (0.007, 0.03)), (12, 8, 2, "graded", (0.007, 0.03)),
             (24, 8, 1, "graded", near), (24, 12, 1, "graded", near)]),
    }


def vacuum_case(n_elements: int, harmonics: int):
    """:func:`vacuum_backbone` as a task (its branch without run-time context)."""
    br, row = vacuum_backbone(n_elements, harmonics)
    br.context = {}
    return br, row


def rotating_wave_case(n_elements: int, layout: str | None) -> dict:
    """F of the rotating wave at the :data:`REPORT` amplitudes (``layout`` None: vacuum).

    In air also ``n_fluid`` and ``range`` (the A/L over which the family exists); None
    where it does not reach an amplitude. ``curve``: ``(F, A/L)`` of the whole family
    (the figure's), from the same branch (traced once per run:
    :func:`~contband.systems.string.rotating_wave.rotating_wave_branch`).
    """
    if layout is None:
        s = cb.VacuumString(velocity=VELOCITY, n_elements=n_elements)
        r = {a: rotating_wave(s, a)["F"] for a in REPORT}
        b = rotating_wave_branch(s)
        return dict(r, curve=(b["F"], b["amplitude"]))
    band = BandInAir(velocity=VELOCITY, n_elements=n_elements, fluid_mesh=layout)
    r = {"n_elements": n_elements, "fluid_mesh": layout, "n_fluid": band.n_fluid}
    for a in REPORT:
        try:
            est = rotating_wave(band, a)
            r[a] = est["F"]
            r["range"] = (est["amplitude_min"], est["amplitude_max"])
        except ContbandError:
            r[a] = None
    b = rotating_wave_branch(band)
    r["curve"] = (b["F"], b["amplitude"])
    return r


def air_case(n_elements: int, harmonics: int, level: int, layout: str, amplitude):
    """:func:`air_backbone` as a task (its branch without run-time context)."""
    br, row = air_backbone(n_elements, harmonics, level, layout, amplitude)
    br.context = {}
    return br, row


def homotopy_case():
    """The air-density homotopy from the vacuum (paper layout L1, H = 8) at A/L = 0.01."""
    band = BandInAir(velocity=VELOCITY, fluid_mesh="paper")
    hom = air_density_homotopy(band, 0.01, harmonics=8, max_points=400)
    hom.name = "air_density_homotopy_V1.4_12el_H8_paper_L1"
    return hom  # its run-time context is dropped by the task (run_tasks)


def _cases(ctx: Context, plan: dict) -> list[tuple[str, object, dict, float]]:
    """Every case of the section: ``(name, function, kwargs, cost)``, all independent.

    ``cost`` orders them longest first (relative, from the full run's log: an HB backbone
    grows with the elements and H, a level-2 fluid mesh about three times).
    """
    cases = [(f"vacuum HB {ne} el. H = {h}", vacuum_case,
              dict(n_elements=ne, harmonics=h), ne * h ** 1.5 / 20)
             for ne, h in plan["vac"]]
    cases += [(f"vacuum rotating wave {ne} el.", rotating_wave_case,
               dict(n_elements=ne, layout=None), ne / 20) for ne in plan["rw_vac"]]
    cases += [(f"air rotating wave {ne} el. {lay}", rotating_wave_case,
               dict(n_elements=ne, layout=lay), ne / 4) for ne, lay in plan["rw_air"]]
    cases += [(f"air HB {ne} el. H = {h} {lay} L{lv} A/L {rng}", air_case,
               dict(n_elements=ne, harmonics=h, level=lv, layout=lay, amplitude=rng),
               ne * h ** 1.5 / 30 * (3.0 if lv > 1 else 1.0))
              for ne, h, lv, lay, rng in plan["air"]]
    if ctx.mode == "full":
        cases.append(("air-density homotopy (paper L1, H = 8)", homotopy_case, {}, 100.0))
    return sorted(cases, key=lambda c: -c[3])


def _curves(plan: dict) -> list[tuple[int, bool]]:
    """The figure's rotating-wave curves: 12 elements, and the finest strings computed."""
    out = [(12, False), (12, True)]
    fine_air = max(ne for ne, lay in plan["rw_air"] if lay == "graded")
    if fine_air > 12:
        out += [(fine_air, True), (max(plan["rw_vac"]), False)]
    return out


def _compute(ctx: Context, plan: dict) -> dict:
    """Every case of the plan over the run's workers, regrouped as the tables use them."""
    cases = _cases(ctx, plan)
    ctx.log(f"supercritical: vacuum HB {plan['vac']}, air rotating waves {plan['rw_air']}, "
            f"air HB {[c[:4] for c in plan['air']]}"
            + (", the air-density homotopy" if ctx.mode == "full" else ""))
    done = ctx.map("supercritical", [c[:3] for c in cases])
    by = {(c[1], tuple(c[2].values())): done[c[0]] for c in cases}
    return {
        "vac": {(ne, h): by[vacuum_case, (ne, h)] for ne, h in plan["vac"]},
        "rw_rows": {ne: by[rotating_wave_case, (ne, None)] for ne in plan["rw_vac"]},
        "rw_air_rows": [by[rotating_wave_case, (ne, lay)] for ne, lay in plan["rw_air"]],
        "air": {(ne, h, lv, lay): by[air_case, (ne, h, lv, lay, rng)]
                for ne, h, lv, lay, rng in plan["air"]},
        "hom": by.get((homotopy_case, ())),
        "rw_curves": {_curve_key(ne, air): by[rotating_wave_case,
                                              (ne, "graded" if air else None)]["curve"]
                      for ne, air in _curves(plan)},
    }


def _curve_key(ne: int, air: bool) -> tuple[str, str]:
    """The figure's label and line style of a rotating-wave curve."""
    fine = ne > 12
    style = ("g--" if fine else "b:") if air else ("k--" if fine else "k:")
    return f"{'air' if air else 'vacuum'} rotating wave, {ne} el.", style


def _rw_fine(rw_air_rows) -> dict:
    """The rotating wave in air on the finest string of the graded fluid mesh."""
    return max((r for r in rw_air_rows if r["fluid_mesh"] == "graded"),
               key=lambda r: r["n_elements"])


def _values(sec: Section, vac, rw_rows, air, rw_air_rows, hom) -> None:
    """``F_vac_V14_A001``, ``F_air_V14_A001`` and the branches, into ``sec``."""
    main_vac, vrow = vac[12, 8]
    f_vac = vrow["F"].get("0.0100")
    fine = max(rw_rows)
    sec.values["F_vac_V14_A001"] = Value(
        f_vac, settings(12, "vacuum", 8),
        f"the rotating-wave family (12 el.: {rw_rows[12][0.01]:.4f}), which converges to "
        f"{rw_rows[fine][0.01]:.4f} at {fine} elements; the paper's 0.51 is its 12-element "
        f"value ({100 * (f_vac / 0.51 - 1):+.1f} %); finer FE backbones meet internal-resonance "
        "branch points before A/L = 0.01")
    sec.branches.append(main_vac)
    if hom is not None:
        sec.branches.append(hom)
    main_air, arow = air[12, 8, 1, "graded"]
    rw_fine = _rw_fine(rw_air_rows)
    sec.values["F_air_V14_A001"] = Value(
        _f(arow, "first"), settings(12, arow["fluid"], 8),
        f"first (rotating-wave) family, H-converged, ends at A/L = {arow['top']['amplitude']:.4f}"
        f" (F -> 0); string-converging rotating wave {rw_fine[0.01]:.4f} at "
        f"{rw_fine['n_elements']} el.; the return family gives {_fmt(_f(arow, 'return'))} at "
        "H = 8, near the paper's 0.127, but it is not H-converged (its F moves with H, the "
        "section's table); the loading section shows what air loading the paper's 0.127 "
        "needs on the first family")
    sec.branches.append(main_air)
    for br, _ in air.values():
        if br is not main_air:
            sec.branches.append(br)


def _tables(vac, rw_rows, air, rw_air_rows, hom) -> list[str]:
    """The vacuum and air tables: HB backbones and rotating waves."""
    rows = []
    for (ne, h), (_, r) in vac.items():
        sing = r["first_singular"]
        rows.append([ne, h, r["F0"], _fmt(r["F"].get("0.0078")), _fmt(r["F"].get("0.0100")),
                     "none" if sing is None else f"{sing[0]} at A/L = {sing[1]:.4f} "
                                                 f"(F = {sing[2]:.3f})"])
    tables = ["Vacuum, HB backbones from the linear limit (exact F(0) = 0.96):\n\n"
              + markdown_table(["string elements", "H", "F(A = 0)", "F(0.0078)",
                                "F(0.01)", "first BP/LP"], rows)]
    tables.append("Vacuum, rotating-wave family (no continuation):\n\n" + markdown_table(
        ["string elements", "F(0.0078)", "F(0.01)"],
        [[ne, r[0.0078], r[0.01]] for ne, r in rw_rows.items()]))
    rows = []
    for (ne, h, lv, lay), (_, r) in air.items():
        rows.append([ne, h, f"{lay} L{lv}", _fmt(_f(r, "first", "0.0078")),
                     _fmt(_f(r, "first")), f"{r['top']['amplitude']:.4f} / "
                     f"{r['top']['F']:.4f}", _fmt(_f(r, "return")),
                     _fmt(_f(r, "return", "0.0078")), f"{r['seconds']:.1f}"])
    if hom is not None:
        rows.append([12, 8, "paper L1", "–",
                     f"{hom.points[-1].data['F']:.4f} (air-density homotopy)", "–",
                     "–", "–", "–"])
    tables.append(
        "Air, HB backbones started from the rotating wave at A/L = 0.01 (first family up to "
        "the largest amplitude, return family after it; '–': not on the traced range):\n\n"
        + markdown_table(["string elements", "H", "fluid mesh", "first F(0.0078)",
                          "first F(0.01)", "top A/L / F", "return F(0.01)",
                          "return F(0.0078)", "s"], rows))
    tables.append(
        "Air, rotating-wave family (linear air mode at the raised tension; 'range': the A/L "
        "over which it exists on that mesh):\n\n" + markdown_table(
            ["string elements", "fluid mesh (L1)", "fluid DOFs", "F(0.0078)", "F(0.01)",
             "range A/L"],
            [[r["n_elements"], r["fluid_mesh"], r["n_fluid"], _fmt(r[0.0078]), _fmt(r[0.01]),
              "–" if "range" not in r else f"{r['range'][0]:.4f} … {r['range'][1]:.4f}"]
             for r in rw_air_rows]))
    return tables


def _text(vac, rw_rows, air, rw_air_rows) -> list[str]:
    """The section's paragraph on vacuum and air."""
    f_vac = vac[12, 8][1]["F"].get("0.0100")
    fine = max(rw_rows)
    arow = air[12, 8, 1, "graded"][1]
    rw_fine = _rw_fine(rw_air_rows)
    h_first = {h: _f(r, "first") for (ne, h, lv, lay), (_, r) in air.items()
               if ne == 12 and lv == 1 and lay == "graded"}
    h_ret = {h: _f(r, "return") for (ne, h, lv, lay), (_, r) in air.items()
             if ne == 12 and lv == 1 and lay == "graded"}
    return [
        f"Vacuum: the 12-element HB backbone gives F(0.01) = {_fmt(f_vac)} (H = 8) against the "
        f"paper's 0.51, and it is the rotating-wave family ({rw_rows[12][0.01]:.4f}). That family "
        f"converges in the string elements to {rw_rows[fine][0.01]:.4f} ({fine} el.); the FE "
        "backbone from the linear limit follows it on coarse strings but meets branch points "
        "(internal resonances of the commensurate spectrum n|1 - V²|) at smaller amplitudes "
        "as the string is refined.",
        f"Air: F(0.01) = {_fmt(_f(arow, 'first'))} on the first family (12 el., H = 8, "
        f"{arow['fluid']})"
        + (("; for H = " + ", ".join(f"{h}: {_fmt(v)}" for h, v in sorted(h_first.items()))
            + " it does not move (H-converged)") if len(h_first) > 1 else "")
        + f"; the rotating-wave estimate agrees ({arow['estimate']:.4f}). The return family "
        "at 0.01: " + ", ".join(f"H = {h}: {_fmt(v)}" for h, v in sorted(h_ret.items()))
        + (": it depends on H" if len(h_ret) > 1 else " (it depends on H: 0.188, 0.126, "
           "0.112 for H = 4, 8, 12 in the default run)")
        + "; its H = 8 value lies near the paper's 0.127 (the paper's harmonics criterion "
        "gives H = 4 ... 32, so it may have computed this family). We report the first "
        "family as ours: it is H-converged, it is what the rotating-wave construction and the "
        "air-density homotopy (full mode; docs/supercritical.md) reach, and it "
        f"string-converges ({rw_fine[0.01]:.4f} at {rw_fine['n_elements']} elements).",
    ]


def run(ctx: Context) -> Section:
    """§4.3 at V = 1.4: ``F_vac_V14_A001`` and ``F_air_V14_A001`` with their convergence."""
    t0 = time.perf_counter()
    sec = Section("supercritical", "§4.3: free vibration at V = 1.4, A/L = 0.01")
    plan = _plan(ctx)
    r = _compute(ctx, plan)
    vac, rw_rows, air, rw_air_rows, hom = (r[k] for k in ("vac", "rw_rows", "air",
                                                            "rw_air_rows", "hom"))
    _values(sec, vac, rw_rows, air, rw_air_rows, hom)
    sec.tables += _tables(vac, rw_rows, air, rw_air_rows, hom)
    sec.text += _text(vac, rw_rows, air, rw_air_rows)
    sec.figures.append((_figure(ctx, vac[12, 8][0], air[12, 8, 1, "graded"][0],
                                r["rw_curves"]),
                        "V = 1.4: A/L against F, vacuum and air (12 elements, H = 8, graded "
                        "fluid level 1), rotating-wave curves and the paper's two points"))
    sec.data["air_rows"] = [r for _, r in air.values()]
    sec.data["vacuum_rows"] = [r for _, r in vac.values()]
    sec.seconds = time.perf_counter() - t0
    ctx.log(f"supercritical: done in {sec.seconds:.1f} s")
    return sec
