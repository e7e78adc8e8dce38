"""[KL09] §4.3: the tables, values and text of the surfaces section.

The backbone, comparison and Fig. 9 tables, the backbones that missed their harmonic
tolerance, the values quoted against the paper (:func:`values`: the air-over-vacuum ratio
of Fig. 6, the frequency limit of Fig. 7, the harmonic range, the nonlinear critical speed
of Fig. 8, the phase spans of Fig. 9) and the section's explanatory text.
"""

from __future__ import annotations

import math

import numpy as np

from contband.analyses.surface import compare_level
from contband.paper.results import Value, markdown_table
from contband.paper.surfaces_compute import (
    ModelResult,
    agreement,
    continuous_length,
    continuous_part,
    first_line,
    frequency_at,
    harmonic_range,
    jump_text,
    minimum_speed,
)
from contband.paper.surfaces_plan import (
    AMPLITUDE_MAX,
    F_SUSPECT,
    FIG8_CRITICAL,
    FIG9,
    control_text,
    model_text,
)


# -- tables ---------------------------------------------------------------------------------
def backbone_table(results: dict[str, ModelResult]) -> str:
    """Per model and speed: points, F(A=0), F(A1), H max, status or why there is none."""
    rows = []
    for lab, r in results.items():
        for v, br in zip(r.surface.velocities, r.surface.branches):
            if not len(br):
                why = first_line(br.settings.get("refusal", br.status.value))
                rows.append([lab, float(v), 0, "", "", "", f"no branch: {why}"])
                continue
            n = r.surface.window_length(br)
            f = br.column("F")
            status = br.status.name
            if float(v) in r.suspect:
                status = f"suspect, left out: {r.suspect[float(v)]}"
            rows.append([lab, float(v), len(br), float(f[0]), float(f[n - 1]),
                         int(br.column("harmonics").max()), status])
    return markdown_table(["model", "V", "points", "F(A=0)", f"F(A/L={AMPLITUDE_MAX:g})",
                           "H max", "status"], rows)


def comparison_table(results: dict[str, ModelResult]) -> str:
    """Every direct continuation against the surface's level set."""
    rows = []
    for lab, r in results.items():
        for br in r.kind("fig7") + r.kind("fig8"):
            kind = br.settings["paper_kind"]
            lev = br.settings["paper_level"]
            w = br.settings["paper_window"]
            what = (f"Fig. 7, F = {lev:g}" if kind == "fig7" else f"Fig. 8, A/L = {lev:g}")
            if not len(br):
                rows.append([lab, what, f"{w[0]:g}..{w[1]:g}", 0, "no branch: "
                             + first_line(br.settings.get("refusal", "")), "", "", ""])
                continue
            lam = br.column("lam")
            col = "amplitude" if kind == "fig7" else "F"
            level = (r.good.frequency_level(lev) if kind == "fig7"
                     else r.good.amplitude_level(lev))
            s = agreement(compare_level(level, br, col))
            same = (f"{s['same'][0]} pts, max {s['same'][1]:.1e} ({s['same'][2]:.1e} rel.)"
                    if "same" in s else "-")
            rest = "; ".join(f"{'other sheet' if k == 'sheet' else 'other H'}: {s[k][0]} pts, "
                             f"{s[k][3]:.1e}..{s[k][2]:.1e} rel." for k in ("sheet", "other_h")
                             if k in s) or "-"
            held = "-"
            if kind == "fig8":
                held = f"{np.abs(br.column('amplitude') / lev - 1).max():.1e}"
            start = br.settings.get("start", "")
            span = f"V {lam.min():.3f}..{lam.max():.3f}" + (f", start {start}" if start else "")
            if jump_text(br):
                span += f", {jump_text(br)}"
            rows.append([lab, what, f"{w[0]:g}..{w[1]:g}", len(br),
                         f"{span}, H {int(br.column('harmonics').max())}, {br.status.name}",
                         same, rest, held])
    return markdown_table(["model", "level", "window", "points", "direct branch",
                           "same H, same solution (max diff)", "other", "A/L held (rel.)"],
                          rows)


def fig9_table(results: dict[str, ModelResult]) -> str:
    """The Fig. 9 points: F, phase span, mid-span and span-max amplitude, H, source."""
    rows = []
    for lab, r in results.items():
        for row in r.fig9:
            if "F" not in row:
                rows.append([lab, row["V"], row["A"], "", "", "", "", "", "",
                             f"no branch: {row['why']}"])
                continue
            src = row["source"] + (f"; {row['other']}" if "other" in row else "")
            rows.append([lab, row["V"], row["A"], row["F"], row["span"], row["mid"], row["top"],
                         row["top"] / row["mid"], row["H"], src])
    return markdown_table(["model", "V", "A/L", "F", "phase span [rad]", "mid-span A/L",
                           "span-max A/L", "max/mid", "H", "source"], rows)


# -- the section ----------------------------------------------------------------------------
def _settings(r: ModelResult) -> str:
    return f"{r.plan.label}: {model_text(r.system)}; {control_text(r.plan.control)}"


def tolerance_missed(results: dict) -> list[str]:
    """Where a backbone missed its accuracy contract: ``"<model> V = <speed>"``.

    Every backbone with a point flagged ``tolerance_met`` False: the surface's own
    backbones (at the surface's speeds) and the checks (at their window's speed).
    """
    out = []
    for r in results.values():
        pairs = [*zip(r.good.velocities, r.good.branches),
                 *((b.settings["paper_window"][0], b) for b in r.kind("check"))]
        out += [f"{r.plan.label} V = {float(v):g}" for v, b in pairs
                if len(b) and not all(p.data.get("tolerance_met", True) for p in b.points)]
    return out


def values(results: dict[str, ModelResult]) -> tuple[dict[str, Value], list[str]]:
    """The section's values (keys of :mod:`contband.paper.quotes`) and explanatory text."""
    vac, air = results["vacuum"], results["air"]
    both = f"{_settings(vac)} | {_settings(air)}"
    out, text = {}, []
    ratio = _fig6_ratio(vac, air, both)
    if ratio is not None:
        out["fig6_air_over_vacuum"] = ratio
    out["fig7_limit_F"], limit_text = _fig7_limit(air)
    text.append(limit_text)
    out["harmonics_range"] = _harmonics_range(results, both)
    out["fig8_critical_speed"] = _fig8_critical_speed(results, both)
    out["fig9_phase"], flag = _fig9_phase(vac, air, both)
    if flag:
        text.append(f"**Fig. 9 in air.** [KL09]: 'The modes do not change so much on account "
                    f"of the surrounding air at subcritical velocities'. Not so here: {flag}.")
    return out, text


def _fig6_ratio(vac: ModelResult, air: ModelResult, both: str) -> Value | None:
    """Fig. 6: air / vacuum at the linear limit over the subcritical speeds (``None``: none)."""
    ratios = []
    for v, br in zip(air.good.velocities, air.good.branches):
        if v < 1 and np.any(vac.good.velocities == v):
            ratios.append((float(v), br.column("F")[0] / vac.good.branch(v).column("F")[0]))
    if not ratios:
        return None
    rv = np.array(ratios)
    r0 = dict(ratios).get(0.0, math.nan)
    # a stationary added mass mu (per unit string mass) gives F_air / F_vac =
    # 1 / sqrt(1 + mu (1 - V^2)): the ratio rises towards 1 at the critical speed
    mu = 1.0 / r0**2 - 1.0
    model = 1.0 / np.sqrt(1.0 + mu * (1.0 - rv[:, 0] ** 2))
    listed = ", ".join(f"{r:.3f} at V = {v:g}" for v, r in ratios)
    return Value(
        r0, both, f"not constant: {listed}; it follows a stationary added mass, "
        f"1/sqrt(1 + mu(1 - V^2)) with mu = {mu:.2f} from V = 0, to "
        f"{np.abs(rv[:, 1] / model - 1).max():.1%} (the paper's 'about one fifth' at V < 1); "
        "the value at V = 0 differs from 0.2 through the fluid domain and mesh (see the "
        "domain section)",
        text=f"{rv[:, 1].min():.2f}–{rv[:, 1].max():.2f} (V = {rv[0, 0]:g}...{rv[-1, 0]:g}, "
             "A/L = 0)")


def _fig7_limit(air: ModelResult) -> tuple[Value, str]:
    """Fig. 7: the frequency limit = the linear F(V = 0) in air; the value and its text."""
    f0 = float(air.good.branch(0.0).column("F")[0]) if np.any(air.good.velocities == 0) \
        else math.nan
    checks = []
    for br in air.kind("fig7"):
        if not len(br) or br.settings["paper_window"][0] != 0.0:
            continue
        lev, start = br.settings["paper_level"], br.settings.get("start")
        a0, v0 = br.column("amplitude")[0], br.column("lam")[0]
        where = (f"at V = 0 at A/L = {a0:.4f}" if start == "backbone"
                 else f"at A = 0 at V = {v0:.3f}")
        agree = "as expected" if (start == "backbone") == (lev > f0) else "NOT as expected"
        checks.append(f"F = {lev:g} ({'above' if lev > f0 else 'below'} it) starts {where}, "
                      f"{agree}")
    value = Value(
        f0, _settings(air),
        "our linear F(V = 0) in air; the paper's 0.221 is its linear F(V = 0) (Fig. 2, 'about "
        "one fifth' of 1), ours differs through the domain and fluid mesh; verified: "
        + ("; ".join(checks) or "no direct fixed-F continuation from V = 0 in this mode"))
    text = (
        "**Fig. 7 limit.** [KL09]: 'There is a limit on the frequency (F = 0.221) beyond which "
        "the lower amplitude ranges are not obtainable.' The paper does not say what 0.221 is; "
        "the backbones are hardening and the linear F falls with V below V = 1, so a fixed-F "
        "curve has a low-amplitude part only if F is below the largest subcritical linear "
        f"frequency, F(V = 0): here {f0:.4f} in air. The direct continuations confirm it: "
        + ("; ".join(checks) or "-") + ". Above V = 1 the linear F in air rises again "
        "steeply, so low amplitudes reappear there; the limit concerns V < 1.")
    return value, text


def _harmonics_range(results: dict[str, ModelResult], both: str) -> Value:
    """The harmonic counts used: the surfaces' backbones and the checks, by their control."""
    air = results["air"]
    ctl, chk = air.plan.control, air.plan.check
    main_rng = harmonic_range([b for r in results.values() for b in r.good.branches])
    chk_rng = harmonic_range([b for r in results.values() for b in r.kind("check")])
    chk_v = sorted({(r.plan.label, b.settings["paper_window"][0]) for r in results.values()
                    for b in r.kind("check")})
    by_eps2 = main_rng if ctl.get("eps2") is not None else (
        chk_rng if chk.get("eps2") is not None else None)
    missed = tolerance_missed(results)
    parts = [f"{control_text(ctl)}: H {main_rng[0]}–{main_rng[1]} on the surfaces' backbones"
             if main_rng else ""]
    if chk_rng:
        parts.append(f"{control_text(chk)}: H {chk_rng[0]}–{chk_rng[1]} on the backbones at "
                     + ", ".join(f"{lab} V = {v:g}" for lab, v in chk_v))
    rng = by_eps2 or main_rng
    return Value(
        float(rng[1]) if rng else None, both,
        "; ".join(p for p in parts if p) + "; [KL09]: 4–32 with eps2 = 0.1"
        + (f"; points missing their tolerance on: {', '.join(sorted(set(missed)))}"
           if missed else ""),
        text=f"{rng[0]}–{rng[1]}" if rng else "none")


def _fig8_critical_speed(results: dict[str, ModelResult], both: str) -> Value:
    """Fig. 8: the speed where F at fixed A/L is smallest, per level and model."""
    vac, air = results["vacuum"], results["air"]
    stmt, v_air = [], None
    for a in sorted({br.settings["paper_level"] for r in results.values()
                     for br in r.kind("fig8")}):
        bits = []
        for r in (air, vac):
            br = next((b for b in r.kind("fig8") if b.settings["paper_level"] == a), None)
            m = minimum_speed(br) if br is not None and len(br) else None
            if m is not None:
                f1 = frequency_at(continuous_part(br), 1.0)
                bits.append(f"{r.plan.label} V = {m[0]:.3f} (F = {m[1]:.4f}"
                            + (f", F(V=1) = {f1:.4f}" if math.isfinite(f1) else "") + ")")
                if r is air and a == FIG8_CRITICAL:
                    v_air = m[0]
                continue
            bits.append(_no_minimum(r, br, a))
        if bits:
            stmt.append(f"A/L = {a:g}: " + ", ".join(bits))
    return Value(
        v_air, both, f"value: air at A/L = {FIG8_CRITICAL:g}; the speed of the smallest F at "
        "fixed amplitude (the nonlinear critical speed) against V = 1 in the linear limit; "
        "the paper states the trend only ('increases slightly due to the combined effect of "
        "the surrounding air and the geometrical nonlinearity')",
        text="; ".join(stmt) or "no fixed-amplitude branch")


def _no_minimum(r: ModelResult, br, a: float) -> str:
    """Where the direct branch at A/L = ``a`` has no minimum past V = 1: the level set's."""
    why = "no direct continuation at this level"
    if br is not None and len(br):
        n = continuous_length(br)
        folds = [i for i, p in enumerate(br.points[:n]) if p.label == "LP"]
        end = "folds" if folds else "jumps" if n < len(br) else "ends"
        n = folds[0] + 1 if folds else n
        why = (f"the direct branch {end} at V = {br.column('lam')[n - 1]:.3f} "
               f"(F = {br.column('F')[n - 1]:.4f}) before a minimum past V = 1")
    lv, lf = r.good.amplitude_level(a).primary()
    if lf.size:
        k = int(np.argmin(lf))
        edge = ", the last speed with a backbone" if k == lf.size - 1 else ""
        return (f"{r.plan.label} V = {lv[k]:g} on the grid{edge} (F = {lf[k]:.4f};"
                f" {why})")
    return f"{r.plan.label}: {why}"


def _fig9_phase(vac: ModelResult, air: ModelResult, both: str) -> tuple[Value, str]:
    """Fig. 9: the phase spans, and the air's effect on them (``""`` if not measured)."""
    spans = []
    for r in (air, vac):
        bits = []
        for v, _ in FIG9:
            rr = [row for row in r.fig9 if row["V"] == v]
            s = " → ".join(f"{row['span']:.2f}" if "span" in row else "none" for row in rr)
            bits.append(f"V = {v:g}: {s}")
        spans.append(f"{r.plan.label}: " + ", ".join(bits))
    flag = _air_phase_flag(vac, air)
    value = Value(
        None, both, "phase span of the first harmonic over the interior nodes, small → large "
        "amplitude (V = 1.4: 0.0078 → 0.01); the linear travelling wave gives "
        "pi V (1 - 2/n_e) in vacuum" + (f"; {flag}" if flag else ""),
        text="; ".join(spans) + " rad")
    return value, flag


def _air_phase_flag(vac: ModelResult, air: ModelResult, v: float = 0.6) -> str:
    r"""The air's effect on the travelling phase at ``v``, against first principles.

    Removing the first derivative of :math:`m(1+\mu)w_{tt} + 2mvw_{xt} - T(1-V^2)w_{xx}`
    by :math:`w = e^{i\beta x}\psi` gives :math:`\beta L = \pi V F/(1 - V^2)`: the
    phase span is proportional to F, so a stationary added mass divides it by
    :math:`F_{vac}/F_{air}`.
    """
    rows = {}
    for r in (vac, air):
        row = next((x for x in r.fig9 if x["V"] == v and "span" in x), None)
        if row is None:
            return ""
        rows[r.plan.label] = row
    sv, sa = rows["vacuum"]["span"], rows["air"]["span"]
    fv, fa = rows["vacuum"]["F"], rows["air"]["F"]
    return (f"at V = {v:g}, A/L ≈ 0, the phase span is {sa:.2f} rad in air against {sv:.2f} "
            f"in vacuum (a factor {sv / sa:.2f}): the stationary air slows the travelling "
            f"phase by F_vac/F_air = {fv / fa:.2f} (βL = πV F/(1 - V²) for any stationary "
            "added mass), so the air does change the subcritical mode shapes")



def section_text(results: dict[str, ModelResult]) -> list[str]:
    """The section's explanatory paragraphs: the surfaces, the level sets, the guard, Fig. 9."""
    vac, air = results["vacuum"], results["air"]
    out = [
        f"Both surfaces are one backbone per speed ({len(vac.surface)} speeds; "
        f"{model_text(vac.system)} in vacuum, {model_text(air.system)} in air; "
        f"{control_text(air.plan.control)}), each from the linear limit to A/L = "
        f"{AMPLITUDE_MAX:g}. Fig. 6 draws them; Figs. 7 and 8 are their level sets at fixed F "
        "and fixed A/L (exact where the level was located on every backbone) and, dashed, "
        "the same curves computed directly by continuation in V. The first table lists every "
        "backbone; where the model has no free vibration of the fundamental it says why.",
    ]
    for r in (vac, air):
        s7, s8 = agreement(r.fig7[:, 1:]), agreement(r.fig8[:, 1:])
        held = [np.abs(b.column("amplitude") / b.settings["paper_level"] - 1).max()
                for b in r.kind("fig8") if len(b)]
        out.append(
            f"**{r.plan.label}: level sets against direct continuation.** Fig. 7: "
            + (f"{s7['same'][0]} points at equal H on the same solution agree to "
               f"{s7['same'][1]:.1e} in A/L" if "same" in s7 else "no common point")
            + "; Fig. 8: "
            + (f"{s8['same'][0]} points agree to {s8['same'][2]:.1e} relative in F"
               if "same" in s8 else "no common point")
            + (f", and the fixed-amplitude branches hold the requested amplitude to "
               f"{max(held):.1e}" if held else "")
            + ". Rows at another H (the adaptive count is a path history) or on another "
            "sheet of the multivalued surface (after a fold of the direct branch) are "
            "counted separately in the second table; they are not errors of either method.")
    sus = [f"{r.plan.label} V = {v:g}" for r in (vac, air) for v in r.suspect]
    out.append(
        f"**Guard.** A backbone whose F leaves (0, {F_SUSPECT:g}] inside the amplitude window "
        "is not the fundamental's (this caught the spurious supercritical starts before the "
        "physical mode was followed above V = 1); nor is one that uses up its points without "
        "ending or ends in a cluster of branch points of resonances with modes of the mesh "
        "(it wanders through branch points), and one with a quarter of its points "
        "above the harmonic tolerance at the largest count is not converged in H. "
        + (f"It triggered at {', '.join(sus)}: left out of the figures and level sets, see "
           "the first table." if sus else "It did not trigger."))
    out.append(
        "**Fig. 9.** The deflection w(x, t) over one period at the paper's points: snapshots "
        "(crests moving along x show the travelling phase) and x-t maps (inclined stripes). "
        "The phase span is max - min of the unwrapped phase of the first harmonic over the "
        "interior nodes: 0 for a standing wave. At V = 1.4 in air the linear fundamental is "
        "lost on this mesh, so the points come from the finite-amplitude branch started from "
        "the rotating wave (the linear air mode at the tension raised by the amplitude).")
    return out
