r"""The air loading: whether one loading of the band reproduces every air number of [KL09].

[KL09] quotes three numbers of the band in air that fix the strength of the air loading:
the linear frequency at V = 0 (its Fig. 7 limit F = 0.221, which it also calls "about one
fifth" of the vacuum value), the linear frequency F = 0.17 at V = 1.03 and F = 0.127 at
V = 1.4, A/L = 0.01. With air of 1.2 kg/m³ around the band ours are 0.279, 0.11 and 0.175:
all three differ, in the direction of a *weaker* air loading than the paper's. The paper
gives neither its air data nor its domain (its refs. [11, 12]), so the question is whether
one loading parameter moves all three onto the paper's values at once.

The loading parameter is the air density :math:`\rho_f` (the incompressible added mass
:math:`\rho_fS^TH^+S` is proportional to it: it stands for every uniform scaling of the
added-to-band mass ratio, e.g. a lighter band), with the wall distance ``z_extent`` above
and below the band as the geometric alternative (confinement raises the added mass, more
for long waves than for short ones). For each quote this module finds the loading that
reproduces it (Brent's method), with the interval that the quote's rounding allows, on
several string meshes (Richardson extrapolation in the string elements with the observed
order) and fluid levels; the V = 1.4 value is the rotating-wave free vibration (the HB
first family, H-converged: :mod:`~contband.paper.supercritical`), checked by HB at
H = 4 and 8 at the calibrated loading; the compressibility is checked with the coupled
mode. The verdict compares the loadings the three quotes demand.

:func:`run` is the section ``loading`` of ``contband reproduce``; :func:`compute`
(:mod:`contband.paper.loading_study`, re-exported here) does the work for a plan (used
by ``studies/air_loading``).
"""

from __future__ import annotations

import math

from contband.paper.loading_study import (  # noqa: F401 (the public names of the study)
    PLANS,
    RHO_AIR,
    RTOL,
    SCAN,
    TARGET,
    TARGETS,
    Loaded,
    Mesh,
    Plan,
    Root,
    Study,
    Target,
    compressibility,
    compute,
    hb_case,
    minimax,
    richardson,
    solve,
    wall_kind,
)
from contband.paper.results import Section, Value, markdown_table


# -- the section ----------------------------------------------------------------------------
def _f(x, digits: int = 4) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def verdict(roots: dict[str, Root | None]) -> dict:
    """Whether the loadings the quotes demand agree within their rounding intervals.

    ``{"agree": bool, "spread": max/min - 1 of the roots, "apart": the pair furthest
    apart in units of their combined intervals, "minimax": (loading, residual)}``.
    """
    ok = {k: r for k, r in roots.items() if r is not None}
    if len(ok) < 2:
        return {"agree": False, "spread": math.nan, "apart": None, "minimax": None,
                "missing": [k for k, r in roots.items() if r is None]}
    lo, hi = max(r.low for r in ok.values()), min(r.high for r in ok.values())
    vals = [r.value for r in ok.values()]
    worst, pair = 0.0, None
    keys = list(ok)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            ra, rb = ok[a], ok[b]
            sep = abs(ra.value - rb.value) / ((ra.high - ra.low + rb.high - rb.low) / 2)
            if sep > worst:
                worst, pair = sep, (a, b)
    return {"agree": lo <= hi, "spread": max(vals) / min(vals) - 1, "apart": (pair, worst),
            "minimax": minimax(ok), "missing": [k for k, r in roots.items() if r is None]}


def curves(st: Study) -> dict[str, dict[str, list[tuple[float, float]]]]:
    """``{mesh: {quote: [(rho, F), ...]}}``: every evaluated point of the string meshes."""
    out = {}
    for n in st.plan.string_meshes:
        lo = st.meshes[Mesh(n).text]
        out[Mesh(n).text] = {t.key: sorted((r, f) for (k, r), f in lo.cache.items()
                                           if k == t.key and math.isfinite(f)
                                           and 0.8 <= r <= 3.5) for t in TARGETS}
    return out


def draw(data: dict, calibrated: float, save, name: str = "loading.png") -> str:
    """The three quotes against the density per string mesh (``data``: :func:`curves`)."""
    from contband.plotting import new_axes, value_colors

    axs = new_axes(figsize=(14, 4.4), ncols=3)
    meshes = list(data)
    colors, _ = value_colors(range(len(meshes)))
    for ax, t in zip(axs, TARGETS):
        for mesh, c in zip(meshes, colors):
            pts = data[mesh][t.key]
            if len(pts) > 1:
                ax.plot(*zip(*pts), "-", marker=".", ms=3, color=c, label=mesh)
        ax.axhspan(t.paper - t.half, t.paper + t.half, color="r", alpha=0.25, lw=0)
        ax.axhline(t.paper, color="r", lw=1, label=f"[KL09] {t.paper:g} (± its rounding)")
        ax.axvline(RHO_AIR, color="0.4", ls=":", lw=1, label="air, 1.2 kg/m³")
        ax.axvline(calibrated, color="k", ls="--", lw=1,
                   label=f"calibrated to F(0) = 0.221: {calibrated:.3f} kg/m³")
        ax.set_xlabel("air density ρ_f (kg/m³)")
        ax.set_ylabel("F = ω/ω_l0")
        ax.set_title(t.what, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    axs[0].figure.suptitle("The paper's air numbers against the air loading (incompressible "
                           "added mass; V = 1.4: the rotating-wave free vibration)", fontsize=10)
    return save(axs, name)


def tables(st: Study) -> list[str]:
    """The section's tables: quotes against the loading, roots per mesh, walls, checks."""
    ns = st.plan.string_meshes
    base, finest = Mesh(12).text, Mesh(ns[-1]).text
    # the string limit where Richardson applies (three meshes or more), else the finest
    limit = bool(st.extrapolated.get("F0"))
    fin = "converged" if limit else f"{ns[-1]} el."
    rows = []
    for t in TARGETS:
        b, e, f = st.meshes[base], st.extrapolated, st.meshes[finest]
        air, at = e.get("air:" + t.key), e.get("at:" + t.key)
        conv = e.get(t.key)
        root = st.roots[base][t.key]
        air_conv = air[0] if air else math.nan if limit else f.value(t.key, RHO_AIR)
        at_conv = at[0] if at else math.nan if limit else f.value(t.key, st.calibrated)
        root_fin = st.roots[finest][t.key]
        rows.append([
            t.what, f"{t.paper:g} ± {t.half:g}", _f(b.value(t.key, RHO_AIR)),
            _f(air_conv), _f(b.value(t.key, st.calibrated)), _f(at_conv),
            f"{100 * (at_conv / t.paper - 1):+.1f} % ({(at_conv - t.paper) / t.half:+.1f} "
            "roundings)" if math.isfinite(at_conv) else "–",
            root.text if root else "none in the scan",
            (f"{conv[0]:.4g} (order {conv[1]:.2f})" if conv
             else root_fin.text if root_fin and not limit else "–")])
    out = [
        (f"Each quote against the loading (string limit: Richardson on {', '.join(map(str, ns))}"
         " elements, graded fluid level 1, with the observed order" if limit else
         f"Each quote against the loading (12 and {ns[-1]} string elements, the finest here: "
         "a string limit needs three meshes; graded fluid level 1")
        + f"; calibrated density ρ* = {st.calibrated:.4g} kg/m³ reproduces F(V = 0) = 0.221 "
        + ("in that limit" if limit else f"on {ns[-1]} elements") + "):\n\n"
        + markdown_table(["quote", "[KL09]", "ρ = 1.2, 12 el.", f"ρ = 1.2, {fin}",
                          "ρ*, 12 el.", f"ρ*, {fin}", f"residual at ρ*, {fin}",
                          "ρ reproducing it, 12 el. (rounding interval)",
                          f"ρ reproducing it, {fin}"], rows)]
    rows = []
    for name, roots in st.roots.items():
        v = verdict(roots)
        rows.append([name, st.meshes[name].band.n_fluid,
                     *[roots[t.key].text if roots[t.key] else "none" for t in TARGETS],
                     f"{100 * v['spread']:.1f} %" if math.isfinite(v["spread"]) else "–",
                     "yes" if v["agree"] else "no"])
    out.append(
        "The air density each quote demands, per mesh (kg/m³; in brackets the interval its "
        "rounding allows; fluid DOFs of the half model where graded):\n\n" + markdown_table(
            ["mesh", "fluid DOFs", *[f"ρ for {t.key} = {t.paper:g}" for t in TARGETS],
             "spread", "one ρ within all intervals"], rows))
    for name, per in st.walls.items():
        what = "wall distance above and below the band" if name == "z_extent" else (
            "margin of the box on every side")
        ns_w = list(per)
        rows = [[t.what, f"{t.paper:g}"]
                + [per[n]["roots"][t.key].text if per[n]["roots"][t.key] else "none in the scan"
                   for n in ns_w] + [_f(per[ns_w[-1]]["at_F0"][t.key])] for t in TARGETS]
        out.append(
            f"The geometric alternative: the {what} ({name}, m; graded L1, ρ = 1.2; "
            f"{sum(w['meshes'] for w in per.values())} fluid meshes):\n\n" + markdown_table(
                ["quote", "[KL09]"] + [f"{name} reproducing it, {n} el." for n in ns_w]
                + [f"F at the {name} reproducing F0, {ns_w[-1]} el."], rows))
    if st.hb:
        out.append(
            f"The V = 1.4, A/L = 0.01 value at ρ* = {st.calibrated:.4g} by harmonic balance "
            "(12 el., graded L1, rotating-wave start, first family) against the rotating "
            "wave:\n\n" + markdown_table(
                ["H", "F (HB)", "rotating wave", "HB / RW - 1", "max ε2", "s"],
                [[r["H"], _f(r["F"], 5), _f(r["rotating_wave"], 5),
                  f"{r['F'] / r['rotating_wave'] - 1:+.1e}", f"{r['epsilon2']:.1e}",
                  f"{r['seconds']:.1f}"] for r in st.hb]))
    rows = [[k, _f(c, 5), _f(i, 5), f"{c / i - 1:+.1e}" if math.isfinite(c) else "–"]
            for k, (c, i) in st.compressible.items()]
    out.append("Compressibility at ρ* (12 el., graded L1, rigid walls):\n\n"
               + markdown_table(["quote", "coupled mode (compressible)", "incompressible",
                                 "difference"], rows))
    return out


def run(ctx) -> Section:
    """The section ``loading``: the paper's air numbers against one loading parameter."""
    plan = PLANS[ctx.mode]
    sec = Section("loading", "The air loading: one loading for every air number of [KL09]?")
    st = compute(plan, ctx.log, ctx.map)
    ns = plan.string_meshes
    base, fine = Mesh(12).text, Mesh(ns[-1]).text
    conv = {t.key: st.roots[fine][t.key] for t in TARGETS}
    ext = {t.key: st.extrapolated.get(t.key) for t in TARGETS}
    # the string limit where Richardson applies, else the finest string mesh
    limit = {k: (Root(e[0], e[0] - (conv[k].value - conv[k].low),
                      e[0] + (conv[k].high - conv[k].value), conv[k].slope)
                 if e and conv[k] else conv[k]) for k, e in ext.items()}
    v12, vl = verdict(st.roots[base]), verdict(limit)
    rho = st.calibrated
    where = (f"12 string elements; graded level 1 ({st.meshes[base].band.n_fluid} DOFs, half "
             "model), rigid walls, incompressible added mass; linear / rotating wave")
    mu_ratio = rho / RHO_AIR
    sec.values["loading_density"] = Value(
        rho, f"{', '.join(map(str, ns))} string elements ("
        + ("Richardson limit" if st.extrapolated.get("F0") else f"the finest, {ns[-1]}")
        + "); graded level 1, half model, rigid walls, incompressible added mass; linear",
        f"the air density that reproduces the paper's F(V = 0) = 0.221: {mu_ratio:.2f} times "
        "the density of air", text=f"{rho:.3f} kg/m³")
    b = st.meshes[base]
    f0v = st.f0_vacuum
    for t in TARGETS:  # the string limit where Richardson applies, the 12-element value too
        val12 = b.value(t.key, rho)
        at = st.extrapolated.get("at:" + t.key)
        for q in t.quotes:
            # the ratio air / vacuum: over the 12-element vacuum F(0), or its limit 1
            s12 = 1.0 / f0v if q == "fig6_air_over_vacuum" else 1.0
            x = at[0] if at else val12 * s12
            text = (f"{x:.4g} (string limit; {val12 * s12:.4g} on 12 el.)" if at
                    else f"{x:.4g} (12 el.)")
            sec.values["calibrated:" + q] = Value(x, where, f"at ρ* = {rho:.3f} kg/m³",
                                                  text=text)
    # -- the verdict ------------------------------------------------------------------------
    text = [_verdict_text(st, v12, vl, limit, mu_ratio)]
    sec.text += text
    sec.data["summary"] = text[0]
    sec.tables += tables(st)
    sec.figures.append((draw(curves(st), rho, ctx.figure), "The paper's three air numbers "
                        "against the air "
                        "density on three string meshes; the red band is each quote with its "
                        "rounding, the dashed line the density calibrated to F(0) = 0.221"))
    sec.data.update(calibrated=rho, verdict_12=v12, verdict_limit=vl,
                    roots={m: {k: (None if r is None else r.value) for k, r in rs.items()}
                           for m, rs in st.roots.items()},
                    extrapolated=st.extrapolated, walls=st.walls, hb=st.hb,
                    curves=curves(st))
    sec.seconds = st.seconds
    ctx.log(f"loading: done in {sec.seconds:.1f} s")
    return sec


def _verdict_text(st: Study, v12: dict, vl: dict, limit: dict, mu_ratio: float) -> str:
    """The section's conclusion, from the numbers (which quotes one loading reproduces)."""
    rho = st.calibrated
    f0 = limit["F0"]
    fit, misses = [], []
    ns = st.plan.string_meshes
    finest = st.meshes[Mesh(ns[-1]).text]
    for t in TARGETS[1:]:
        r = limit[t.key]
        at = st.extrapolated.get("at:" + t.key) or (finest.value(t.key, rho), None)
        if r is None or not math.isfinite(at[0]):
            continue
        res = (f"{t.key} = {at[0]:.4f} against {t.paper:g} ({100 * (at[0] / t.paper - 1):+.1f} "
               f"%, {(at[0] - t.paper) / t.half:+.1f} times its rounding; it needs "
               f"{r.value:.3g} kg/m³)")
        (fit if r.low <= f0.high and f0.low <= r.high else misses).append((t.key, res))
    base = Mesh(12).text
    l2 = [m for m in st.roots if "L2" in m and m.startswith("12 el., graded")]
    shift = ""
    if l2:
        d = [st.roots[l2[0]][t.key].value / st.roots[base][t.key].value - 1 for t in TARGETS
             if st.roots[l2[0]][t.key] and st.roots[base][t.key]]
        shift = (" The fluid mesh moves the three densities together (level 1 → 2: "
                 + ", ".join(f"{100 * x:+.1f} %" for x in d) + "), so it does not change "
                 "the verdict.")
    per = st.walls.get("z_extent", {})
    walls_text = ""
    if per:
        n = list(per)[-1]
        rw = per[n]["roots"]
        zs = [r.value for r in rw.values() if r]
        walls_text = (f" As walls (z_extent, {n} elements) the quotes demand "
                 + ", ".join(f"{k} ±{r.value:.3f} m" for k, r in rw.items() if r)
                 + (f": a channel {200 * min(zs):.0f}–{200 * max(zs):.0f} cm high around the "
                    "band, which no description of the paper's domain suggests." if zs
                    else "."))
    return (
        f"**Verdict.** With air of 1.2 kg/m³ all three air numbers are those of a weaker "
        f"loading than the paper's. One loading, ρ* = {rho:.3f} kg/m³ (the density that "
        f"gives the paper's F(V = 0) = 0.221 "
        + (f"in the string limit, Richardson on {', '.join(map(str, ns))} elements"
           if st.extrapolated.get("F0") else f"on {ns[-1]} elements, the finest string here")
        + "), reproduces F(0) = 0.221 and with it 'about one fifth', the Fig. 7 limit and the "
        "Fig. 6 ratio"
        + ("".join(f", and {res}" for _, res in fit) if fit else "")
        + (". It does not reproduce " + "; ".join(res for _, res in misses) if misses
           else ": it reproduces all three")
        + ". On the paper's 12-element string the densities the quotes demand are "
        + ", ".join(f"{k} {r.value:.3g}" for k, r in st.roots[base].items() if r)
        + " kg/m³ (spread " + f"{100 * v12['spread']:.0f} %): the 12-element F(1.03) is far "
        "from converged (at ρ*: "
        + f"{st.meshes[base].value('F103', rho):.3f}), so the paper's 0.17 fits a converged "
        "string, not its own 12 elements." + shift
        + f" Physically ρ* is {mu_ratio:.2f} times the density of air: no air in a machine "
        "hall is that dense (it is air at about 1.6 bar, or −90 °C). The same loading comes "
        f"from any uniform scaling of the added-to-band mass ratio μ (a band {mu_ratio:.2f} "
        "times lighter per length, an effective slit about "
        f"{100 * (math.sqrt(mu_ratio) - 1):.0f} % wider, strip theory μ ∝ b²) or from a fluid "
        "mesh that overstates the added mass (the paper's one-element layout with wide side "
        "margins does, through the widened effective slit: domain section)." + walls_text
        + " Our physical default (1.2 kg/m³) stays the reported value; the paper-calibrated "
        "values stand beside it in the quote table.")
