r"""What fluid domain gives the paper's F(V = 0) = 0.221 ("about one fifth"): F(0) against it.

[KL09] gives F(V = 0) in air as "about one fifth" of the vacuum value, and its value as the
limit of Fig. 7, F = 0.221, i.e. an added-mass ratio :math:`\mu = 1/F^2 - 1 \approx 19.5`;
our converged air gives F = 0.279
(:math:`\mu = 11.8`, strip theory 12.2). The paper takes its domain from refs. [11, 12],
which are not available, and gives no air data. This section measures F(V = 0) with the
**exact slit** (single edge nodes: the discrete pressure jump vanishes at the free edges,
so the Galerkin added mass is a lower bound and F an upper bound that converges from
above, docs/fluid.md) against

* the wall distance ``z_extent`` above and below the band, the side margin ``y_margin``
  beyond the band edges, the margin ``x_margin`` beyond the supports, one margin ``d``
  for all three (a box ``d`` larger than the band on every side), and
* the air density (the added mass is proportional to it: this is :math:`\mu`),

and finds by Brent's method the value of each that gives F(V = 0) = 0.221. For contrast it
also shows the default (doubled-edge) mesh, whose side-margin trend is a mesh artefact,
and the paper's one-element layout with wide side margins, which reaches 0.23 with an
ordinary domain. :func:`open_choices` is the compressible, coupled-mode version of the
same question on the default mesh (used by ``studies/linear_band_fig2``).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import brentq

from contband.paper._common import f0_incompressible, fluid_text, settings
from contband.paper.context import Context
from contband.paper.results import Section, Value, markdown_table
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.linear_air import linear_frequency
from contband.systems.string.vacuum import VacuumString

#: The paper's linear F(V = 0) in air: its Fig. 7 limit, "about one fifth" of the vacuum 1.
TARGET = 0.221
#: Brent tolerance on the domain parameter (m, or kg/m^3 for the density).
XTOL = 1e-7
#: Searched intervals (F - 0.221 changes sign in each, measured).
BRACKETS = {"z_extent": (0.02, 0.5), "y_margin": (2e-4, 0.1), "margin": (0.02, 0.5),
            "air_density": (1.2, 6.0)}
SWEEPS = {"z_extent": (0.05, 0.1, 0.3, 0.5, 1.0, 2.0),
          "y_margin": (0.005, 0.02, 0.1, 0.25, 0.5, 1.0, 2.0),
          "x_margin": (0.0, 0.25, 0.5, 1.0),
          "margin": (0.05, 0.1, 0.2, 0.5, 1.0, 2.0),
          "air_density": (0.6, 1.2, 2.4)}
QUICK_SWEEPS = {"z_extent": (0.1, 1.0), "y_margin": (0.02, 0.5), "margin": (0.1, 1.0),
                "air_density": (1.2, 2.4)}


def _params(name: str, value: float) -> dict:
    if name == "margin":
        return {"x_margin": value, "y_margin": value, "z_extent": value}
    return {name: value}


def f0_domain(name: str, value: float, level: int = 1, slit_edges: str = "single") -> float:
    """Incompressible F(V = 0) with one domain parameter (or the air density) changed.

    ``name``: ``z_extent``, ``y_margin``, ``x_margin``, ``margin`` (all three) or
    ``air_density``; graded fluid mesh at ``level``, half model (exact: the graded mesh
    has an even number of elements across the band), rigid walls, 12 string elements.
    """
    band = BandInAir(mesh_level=level, half_model="yes", slit_edges=slit_edges,
                     **_params(name, value))
    return f0_incompressible(band)


def paper_root(name: str, level: int = 1, bracket=None) -> tuple[float, float, int]:
    """``(value, F there, evaluations)``: the ``name`` that gives F(V = 0) = 0.221 (Brent)."""
    count = [0]

    def g(x):
        count[0] += 1
        return f0_domain(name, x, level) - TARGET

    lo, hi = bracket or BRACKETS[name]
    x = brentq(g, lo, hi, xtol=XTOL, rtol=1e-12)
    return float(x), f0_domain(name, x, level), count[0]


def refine(name: str, x: float, level: int, coarse: int) -> tuple[float, float]:
    """``(value, F there)`` on the finer ``level``, from the root ``x`` of level ``coarse``.

    The density by Brent's method (the added mass per unit density is computed once, each
    evaluation is one small eigenproblem); a domain parameter by one Newton step with the
    derivative of the coarse level (a finite difference), as every evaluation builds and
    factorizes a new fluid mesh.
    """
    if name == "air_density":
        x = brentq(lambda r: f0_domain(name, r, level) - TARGET, 0.5 * x, 2.0 * x,
                   xtol=XTOL, rtol=1e-12)
        return float(x), f0_domain(name, x, level)
    dx = 1e-4 * x
    slope = (f0_domain(name, x + dx, coarse) - f0_domain(name, x - dx, coarse)) / (2 * dx)
    x = x + (TARGET - f0_domain(name, x, level)) / slope
    return float(x), f0_domain(name, x, level)


#: The open choices of :func:`open_choices`: ``(parameter, value)``.
OPEN = ([("air_density", x) for x in (1.0, 1.2, 1.4)]
        + [("z_extent", x) for x in (0.5, 1.0, 2.0)]
        + [("y_margin", x) for x in (0.25, 0.5, 1.0)]
        + [("radiation", x) for x in ("none", "z", "all")])


def open_choices(level: int = 1, cases=None) -> list[dict]:
    """F(V = 0) of the coupled (compressible) mode against what [KL09] leaves open.

    On the default doubled-edge mesh at ``level``: air density, z extent, y margin,
    radiation faces (``cases``, default :data:`OPEN`). Rows: ``parameter``, ``value``,
    ``F0``, ``zeta_epmc`` (the EPMC damping ratio).
    """
    rows = []
    for name, x in cases or OPEN:
        f, z, _ = linear_frequency(BandInAir(mesh_level=level, **{name: x}))
        rows.append({"parameter": name, "value": x, "F0": f, "zeta_epmc": z})
    return rows


def _figure(ctx, sweeps, roots, f_vac):
    from contband.plotting import new_axes

    axs = new_axes(figsize=(11, 4.2), ncols=2)
    ax = axs[0]
    for (name, edges), pts in sweeps.items():
        if name in ("air_density", "x_margin", "z_extent") and edges == "doubled" or (
                name == "air_density"):
            continue
        xs, fs = zip(*sorted(pts))
        x0 = [max(x, 1e-3) for x in xs]
        ax.semilogx(x0, fs, "o-" if edges == "single" else "x:",
                    label=f"{name} ({edges} edges)")
    first = True
    for name, (x, _, _) in roots.items():
        if name != "air_density":
            ax.semilogx([x], [TARGET], "k*", ms=9,
                        label=f"F(0) = {TARGET:g} reached" if first else None)
            first = False
    ax.axhline(TARGET, color="r", lw=0.8, label=f"[KL09] F(0) = {TARGET:g}")
    ax.axhline(0.279, color="0.5", lw=0.8, ls="--", label="converged default domain")
    ax.set_title("F(V = 0) against the size of the air domain", fontsize=9)
    ax.set_xlabel("domain size (m): wall distance, margin")
    ax.set_ylabel("F(V = 0) in air")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    ax = axs[1]
    pts = sorted(sweeps["air_density", "single"])
    ax.plot(*zip(*pts), "o-", label="single edges (exact slit)")
    rho = np.linspace(0.3, 6, 100)
    f12 = dict(pts)[1.2]
    mu12 = (f_vac / f12) ** 2 - 1
    ax.plot(rho, f_vac / np.sqrt(1 + mu12 * rho / 1.2), "k:", lw=1,
            label="F_vac / sqrt(1 + μ ρ/1.2)")
    if "air_density" in roots:
        ax.plot([roots["air_density"][0]], [TARGET], "k*", ms=9,
                label=f"F(0) = {TARGET:g} reached")
    ax.axhline(TARGET, color="r", lw=0.8, label=f"F(0) = {TARGET:g}")
    ax.set_title("F(V = 0) against the air density", fontsize=9)
    ax.set_xlabel("air density ρ_f (kg/m³)")
    ax.set_ylabel("F(V = 0) in air")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return ctx.figure(axs, "domain.png")


#: Units and descriptions of the domain parameters swept and solved for.
UNIT = {"z_extent": "m", "y_margin": "m", "margin": "m", "air_density": "kg/m^3"}
WHAT = {"z_extent": "rigid walls at z = ±{x:.4f} m above and below the band (default 1 m)",
        "y_margin": "side walls {x:.4f} m beyond the band edges (default 0.5 m)",
        "margin": "a box {x:.4f} m larger than the band on every side (default 0.5/0.5/1 m)",
        "air_density": "air density {x:.3f} kg/m³ (assumed 1.2)"}


def _plan(ctx: Context) -> dict:
    """The mesh levels, sweeps, roots, slit edges and wide margins of this mode."""
    return {
        "level": ctx.pick(1, 1, 2),
        "check": ctx.pick(None, 2, 3),  # a finer level at the roots
        "sweeps": ctx.pick(QUICK_SWEEPS, SWEEPS, SWEEPS),
        "roots": ctx.pick(("z_extent", "air_density"),
                          ("z_extent", "y_margin", "margin", "air_density"),
                          ("z_extent", "y_margin", "margin", "air_density")),
        "edges": ctx.pick(("single",), ("single", "doubled"), ("single", "doubled")),
        "paper_wide": ctx.pick((), (1.0, 2.0, 3.0), (1.0, 2.0, 3.0, 5.0)),
    }


def check_case(name: str, x: float, level: int, coarse: int) -> tuple[float, tuple | None]:
    """``(F at the root x on the finer level, the root refined there or None)``."""
    finer = f0_domain(name, x, level)
    refined = refine(name, x, level, coarse) if name in ("z_extent", "air_density") else None
    return finer, refined


def wide_case(y_margin: float) -> float:
    """F(V = 0) of the paper's layout (level 1) with side margins ``y_margin``."""
    return f0_incompressible(BandInAir(fluid_mesh="paper", y_margin=y_margin))


def _compute(ctx: Context, plan: dict) -> dict:
    """The sweeps, the roots (and on a finer level), the wide paper layouts, open choices.

    Every evaluation and root search is an independent case (:meth:`Context.map`); the
    finer level's checks start from the roots.
    """
    level, check = plan["level"], plan["check"]
    base = BandInAir(mesh_level=level, half_model="yes", slit_edges="single")
    fl = fluid_text(base)
    f_vac = linear_frequency(VacuumString())[0]
    ctx.log(f"domain: sweeps on graded level {level} ({', '.join(plan['sweeps'])}), "
            f"F(V = 0) = {TARGET:g} in {', '.join(plan['roots'])} (Brent)")
    sweep = [(name, e, v) for name, values in plan["sweeps"].items() for e in plan["edges"]
             if not (e == "doubled" and name == "air_density") for v in values]
    opened = [] if ctx.mode == "quick" else OPEN
    cases = ([(f"root {name}", paper_root, dict(name=name, level=level))
              for name in plan["roots"]]
             + [(f"{name} = {v:g} ({e} edges)", f0_domain,
                 dict(name=name, value=v, level=level, slit_edges=e)) for name, e, v in sweep]
             + [(f"paper layout, y_margin = {y:g}", wide_case, dict(y_margin=y))
                for y in plan["paper_wide"]]
             + [(f"coupled mode, {n} = {x}", open_choices, dict(level=1, cases=[(n, x)]))
                for n, x in opened])
    done = ctx.map("domain", cases)
    sweeps: dict = {}
    for name, e, v in sweep:
        sweeps.setdefault((name, e), []).append((v, done[f"{name} = {v:g} ({e} edges)"]))
    roots = {name: done[f"root {name}"] for name in plan["roots"]}
    finer, refined = {}, {}
    if check is not None:
        ctx.log(f"domain: the roots on level {check}")
        checked = ctx.map("domain", [(f"check {name} = {x:.5g} on level {check}", check_case,
                                      dict(name=name, x=x, level=check, coarse=level))
                                     for name, (x, _, _) in roots.items()])
        for name, (x, _, _) in roots.items():
            finer[name], ref = checked[f"check {name} = {x:.5g} on level {check}"]
            if ref is not None:
                refined[name] = ref
    wide = [(y, done[f"paper layout, y_margin = {y:g}"]) for y in plan["paper_wide"]]
    rows_open = [done[f"coupled mode, {n} = {x}"][0] for n, x in opened]
    return {"fl": fl, "f_vac": f_vac, "sweeps": sweeps, "roots": roots, "finer": finer,
            "refined": refined, "wide": wide, "rows_open": rows_open}


def _values(sec: Section, plan: dict, r: dict) -> None:
    """``domain_<parameter>_paper``: the value of each parameter that gives 0.221."""
    check, finer, refined = plan["check"], r["finer"], r["refined"]
    for name, (x, f, n) in r["roots"].items():
        chk = (f"; on level {check} F = {finer[name]:.4f} there" if name in finer else "")
        if name in refined:
            chk += (f", F = {TARGET:g} at {refined[name][0]:.4g} {UNIT[name]} (F = "
                    f"{refined[name][1]:.5f})")
        sec.values[f"domain_{name}_paper"] = Value(
            x, settings(12, r["fl"] + ", incompressible"),
            WHAT[name].format(x=x) + f" gives F(V = 0) = {f:.6f} ({n} Brent evaluations"
            f"){chk}; not what any description of the paper's domain suggests",
            text=f"{x:.4g} {UNIT[name]}")


def _tables(plan: dict, r: dict) -> list[str]:
    """The sweeps, the roots, the wide paper layouts and the open choices."""
    level, check, finer, refined = plan["level"], plan["check"], r["finer"], r["refined"]
    header = ["parameter", "edges"] + [""] * max(len(v) for v in plan["sweeps"].values())
    rows = []
    for (name, e), pts in r["sweeps"].items():
        cells = [f"{v:g}: {f:.4f}" for v, f in pts]
        rows.append([name, e] + cells + [""] * (len(header) - 2 - len(cells)))
    tables = [
        f"F(V = 0) against the domain (graded level {level}, half model, rigid walls, "
        "incompressible; 'value: F'; single edges = exact slit, doubled = the default "
        "mesh; default domain: x and y margins 0.5 m, z extent 1 m):\n\n"
        + markdown_table(header, rows)]
    rows = [[name, f"{x:.6g} {UNIT[name]}", f"{f:.7f}", n,
             f"{finer[name]:.4f}" if name in finer else "–",
             f"{refined[name][0]:.5g} {UNIT[name]} (F = {refined[name][1]:.5f})"
             if name in refined else "–"]
            for name, (x, f, n) in r["roots"].items()]
    tables.append(
        f"F(V = 0) = {TARGET:g} (Brent, xtol {XTOL:g}; level {level}; then F there on a finer "
        "level, and the root on it: Brent for the density, one Newton step for the wall "
        "distance):\n\n" + markdown_table(
            ["parameter", f"value for F = {TARGET:g}", "F there", "evaluations",
             f"F on level {check}" if check else "finer level",
             f"F = {TARGET:g} on level {check}" if check else "finer root"], rows))
    if r["wide"]:
        tables.append(
            "The paper's layout (one element across the band, doubled edges, level 1) with "
            "wide side margins: the first margin element grows with the margin and widens the "
            "effective slit (a mesh artefact):\n\n" + markdown_table(
                ["y margin (m)"] + [f"{y:g}" for y, _ in r["wide"]],
                [["F(V = 0)"] + [f"{f:.4f}" for _, f in r["wide"]]]))
    if r["rows_open"]:
        tables.append(
            "The coupled, compressible mode on the default mesh (graded L1, doubled edges) "
            "against the open choices (EPMC damping ratio with radiation):\n\n"
            + markdown_table(["parameter", "value", "F(V = 0)", "ζ EPMC"],
                             [[o["parameter"], o["value"], f"{o['F0']:.5f}",
                               f"{o['zeta_epmc']:.2e}"] for o in r["rows_open"]]))
    return tables


def _text(plan: dict, r: dict) -> list[str]:
    """The section's paragraphs: the roots, what they mean, their mesh dependence."""
    f_vac, wide, finer = r["f_vac"], r["wide"], r["finer"]
    f_default = dict(r["sweeps"]["z_extent", "single"]).get(1.0)
    mu_fifth = (f_vac / TARGET) ** 2 - 1
    mu_ours = (f_vac / f_default) ** 2 - 1 if f_default else float("nan")
    parts = [f"{name} = {x:.4g} {UNIT[name]}" for name, (x, _, _) in r["roots"].items()]
    text = [
        f"With the exact slit on the default domain F(V = 0) = {f_default:.4f} "
        f"(μ = (F_vac/F)² − 1 = {mu_ours:.1f}); the paper's F(0) = 0.221 needs "
        f"μ = {mu_fifth:.1f}. "
        "Every confinement raises the added mass monotonically (walls close to the band block "
        "the flow around it), so each domain parameter alone has a value that gives 0.221: "
        + "; ".join(parts) + ".",
        "None of these is an ordinary domain for a 0.47 m wide band in a machine hall (the "
        "paper does not describe its domain; its refs. [11, 12] are not available). The most "
        "likely explanations are a different effective slit in its mesh (one element across "
        "the band with doubled edges and coarse margins"
        + (f" gives {min(f for _, f in wide):.3f} with {max(y for y, _ in wide):g} m side "
           "margins, a mesh artefact" if wide else "")
        + ") or different air data.",
    ]
    if finer:
        text.append(
            f"Mesh dependence: on level {plan['check']} the level-{plan['level']} roots give "
            "F = " + ", ".join(f"{f:.4f} ({name})" for name, f in finer.items())
            + "; re-found there: " + ", ".join(
                f"{name} = {x:.4g} {UNIT[name]}" for name, (x, _) in r["refined"].items())
            + ". A side-margin root of a few millimetres sits in the edge singularity of the "
            "pressure jump and moves most with the mesh; it is an order of magnitude, not a "
            "converged value.")
    return text


def run(ctx: Context) -> Section:
    """The domain study: F(V = 0) against the domain and the density, and the roots."""
    t0 = time.perf_counter()
    sec = Section("domain", "The domain: what gives the paper's F(V = 0) = 0.221")
    plan = _plan(ctx)
    r = _compute(ctx, plan)
    _values(sec, plan, r)
    sec.tables += _tables(plan, r)
    sec.text += _text(plan, r)
    sec.figures.append((_figure(ctx, r["sweeps"], r["roots"], r["f_vac"]),
                        "F(V = 0) in air against the domain size (left) and the air density "
                        "(right); stars: the values that give the paper's 0.221"))
    sec.data["roots"] = {k: {"value": x, "F": f, "level": plan["level"]}
                         for k, (x, f, _) in r["roots"].items()}
    sec.data["refined"] = {k: {"value": x, "F": f, "level": plan["check"]}
                           for k, (x, f) in r["refined"].items()}
    sec.seconds = time.perf_counter() - t0
    ctx.log(f"domain: done in {sec.seconds:.1f} s")
    return sec
