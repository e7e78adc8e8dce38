r"""[KL09] Fig. 2: the linear fundamental :math:`F = \omega/\omega_{l0}` against V.

Every frequency is that of the physically identified mode 1
(:func:`~contband.systems.fluid.linear_air.linear_frequency`): V = 1 is refused (every
:math:`F_n = n|1 - V^2|` vanishes), supercritical modes are followed in V from V = 1+,
a grid-scale FE mode is refused. Where no mode exists the tables say why in one line.

Curves: vacuum, exact :math:`|1 - V^2|` and FE (12 elements); in air (default graded
fluid mesh) with rigid walls and with the radiation condition on all faces; the
stationary-added-mass formula :math:`F = (1 - V^2)/\sqrt{1 + \mu(1 - V^2)}` with the FE
:math:`\mu` and with the :math:`\mu \approx 19.5` that the paper's F(0) = 0.221 (its Fig. 7
limit, "about one fifth") implies.
Also the supercritical fundamental in air against the string elements (it is lost to FE
flutter on coarse strings, docs/supercritical.md).

The functions :func:`fig2_curves` and :func:`supercritical_vs_elements` are the core of
``studies/linear_band_fig2`` too.
"""

from __future__ import annotations

import time

import numpy as np

from contband._core.errors import ContbandError
from contband.paper._common import fluid_text, group_reasons, settings, why_not
from contband.paper.context import Context
from contband.paper.quotes import quote
from contband.paper.results import Section, Value, markdown_table
from contband.references import moving_string_frequencies, stationary_added_mass_frequency
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.linear_air import linear_frequency, modal_mass_ratio
from contband.systems.linear import string_mode
from contband.systems.string.vacuum import VacuumString

#: The speeds of the default Fig. 2 (0 ... 1.5, denser near V = 1).
V_FIG2 = tuple(np.round(np.concatenate([np.linspace(0, 0.95, 20),
                                        [0.97, 0.99, 1.0, 1.01, 1.02, 1.03, 1.04],
                                        np.linspace(1.05, 1.5, 10)]), 4))
V_QUICK = (0.0, 0.3, 0.5, 0.7, 0.9, 0.99, 1.0, 1.03, 1.05, 1.1, 1.4)
#: The paper's linear F(V = 0) in air (its Fig. 7 limit; "about one fifth" of the vacuum 1).
F0_PAPER = 0.221
#: The paper's implied added-mass ratio: F(V = 0) = 1/sqrt(1 + mu) = 0.221.
MU_PAPER = 1.0 / F0_PAPER**2 - 1.0


def frequency_curve(factory, velocities) -> tuple[np.ndarray, dict[float, str]]:
    """F(V) of mode 1 of ``factory(V)`` (NaN where no mode) and one line per missing V."""
    f, reasons = np.full(len(velocities), np.nan), {}
    for i, v in enumerate(velocities):
        try:
            f[i] = linear_frequency(factory(float(v)))[0]
        except ContbandError as exc:
            reasons[float(v)] = why_not(exc, float(v))
    return f, reasons


def mass_ratios(band: BandInAir, f_vacuum: float, f_air: float, phi) -> dict[str, float]:
    r"""Added-mass ratios :math:`\mu` of mode 1 at V = 0.

    ``strip``: the 2-D strip :math:`\rho\pi b^2/4` per length; ``sine``: a sinusoidal
    load on an infinitely wide band, :math:`2\rho bL/\pi`; ``fe_static``: the Rayleigh
    quotient of the FE incompressible added mass on the mode; ``fe_F0``:
    :math:`(F_{vac}/F_{air})^2 - 1` from the two FE frequencies.
    """
    rho, b = band.p["air_density"], band.p["width"]
    length, m = band.p["length"], band.p["mass_per_length"]
    return {"strip": rho * np.pi * b**2 / 4 / m, "sine": 2 * rho * b * length / np.pi / m,
            "fe_static": modal_mass_ratio(band, phi), "fe_F0": (f_vacuum / f_air) ** 2 - 1.0}


def fig2_curves(velocities, level: int = 1, fluid_mesh: str = "graded",
                radiation: bool = True, n_elements: int = 12) -> dict:
    """Every Fig. 2 curve at ``velocities`` (arrays; NaN where no mode) and the reasons.

    Keys: ``V``, ``F_vacuum_exact``, ``F_vacuum_fe``, ``F_air``, ``F_air_radiation``
    (NaN if not ``radiation``), ``zeta_air_radiation`` (EPMC damping ratio),
    ``F_stationary_fe`` and ``F_stationary_paper`` (the stationary-added-mass formula with
    the FE mu and with the paper's mu = 19.5), ``mu`` (:func:`mass_ratios`), ``reasons`` (per curve:
    speed -> one line), ``band`` (the rigid-wall model at V = 0).
    """
    v = np.asarray(velocities, dtype=float)
    band = BandInAir(mesh_level=level, fluid_mesh=fluid_mesh, n_elements=n_elements)
    f_fe, why_fe = frequency_curve(lambda x: VacuumString(velocity=x, n_elements=n_elements),
                                   v)
    f_air, why_air = frequency_curve(lambda x: band.with_params(velocity=x), v)
    f_rad, why_rad, z_rad = np.full(v.size, np.nan), {}, np.full(v.size, np.nan)
    if radiation:
        rad = band.with_params(radiation="all")
        for i, x in enumerate(v):
            try:
                f_rad[i], z_rad[i], _ = linear_frequency(rad.with_params(velocity=float(x)))
            except ContbandError as exc:
                why_rad[float(x)] = why_not(exc, float(x))
    f0_vac = linear_frequency(VacuumString(n_elements=n_elements))[0]
    f0, _, phi = linear_frequency(band)
    mu = mass_ratios(band, f0_vac, f0, phi)
    with np.errstate(invalid="ignore"):
        stat = stationary_added_mass_frequency(1, v, mu["fe_F0"])
        paper = stationary_added_mass_frequency(1, v, MU_PAPER)
    return {"V": v, "F_vacuum_exact": moving_string_frequencies(1, v), "F_vacuum_fe": f_fe,
            "F_air": f_air, "F_air_radiation": f_rad, "zeta_air_radiation": z_rad,
            "F_stationary_fe": stat, "F_stationary_paper": paper, "mu": mu,
            "reasons": {"vacuum FE": why_fe, "air": why_air, "air, radiation": why_rad},
            "band": band}


def supercritical_vs_elements(elements, velocities, level: int = 1,
                              layouts=("graded",)) -> list[dict]:
    """The supercritical fundamental in air against the string elements (rows).

    Incompressible added mass (``string_mode``; the compressibility changes F by < 1e-3
    here); each row has ``n_elements``, ``fluid_mesh``, ``n_fluid``, ``F`` (speed -> F or
    None) and ``reason`` (speed -> one line).
    """
    return [supercritical_row(ne, velocities, level, layout)
            for layout in layouts for ne in elements]


def supercritical_row(n_elements: int, velocities, level: int = 1,
                      layout: str = "graded") -> dict:
    """One row of :func:`supercritical_vs_elements` (a task of the section)."""
    band = BandInAir(mesh_level=level, n_elements=n_elements, fluid_mesh=layout)
    ma = band.static_added_mass()
    row = {"n_elements": n_elements, "fluid_mesh": layout, "n_fluid": band.n_fluid, "F": {},
           "reason": {}}
    for v in velocities:
        try:
            om, _ = string_mode(band.string.with_params(velocity=v), 1, added_mass=ma)
            row["F"][v] = om / band.omega_l0
        except ContbandError as exc:
            row["F"][v] = None
            row["reason"][v] = why_not(exc, v)
    return row


def _at(curves: dict, key: str, v: float) -> float:
    i = int(np.argmin(np.abs(curves["V"] - v)))
    if abs(curves["V"][i] - v) > 1e-12:
        raise KeyError(f"V = {v} not in the curve")
    return float(curves[key][i])


def _figure(ctx: Context, c: dict, level: int) -> str:
    from contband.plotting import new_axes

    axs = new_axes(figsize=(12, 5.6), ncols=2)
    v = c["V"]
    for ax, (lo, hi), top in zip(axs, ((0.0, float(v.max())), (0.9, 1.1)), (1.1, 0.5)):
        vv = np.linspace(lo, hi, 401)
        ax.plot(vv, moving_string_frequencies(1, vv), "k-", lw=1,
                label="vacuum, exact |1 - V²|")
        ax.plot(v, c["F_vacuum_fe"], "ko", ms=3, mfc="none", label="vacuum, FE 12 el.")
        ax.plot(v, c["F_air"], "b.-", label=f"air, rigid walls (graded L{level})")
        if np.isfinite(c["F_air_radiation"]).any():
            ax.plot(v, c["F_air_radiation"], "c--", label="air, radiation on all faces")
        with np.errstate(invalid="ignore"):
            ax.plot(vv, stationary_added_mass_frequency(1, vv, c["mu"]["fe_F0"]), "g:",
                    label=f"stationary added mass, μ = {c['mu']['fe_F0']:.1f}")
            ax.plot(vv, stationary_added_mass_frequency(1, vv, MU_PAPER), "m-.", lw=1,
                    label=f"stationary added mass, μ = {MU_PAPER:.1f} (F(0) = 0.221)")
        ax.plot([0.0, 1.03], [F0_PAPER, 0.17], "rs", mfc="none", ms=8,
                label="[KL09] air: 0.221, 0.17")
        ax.plot([1.05], [0.1], "r^", mfc="none", ms=8, label="[KL09] vacuum: 0.1")
        ax.set_xlim(lo, hi)
        ax.set_ylim(0, top)
        ax.set_xlabel("V = v/c")
        ax.set_ylabel("F = ω/ω_l0")
        ax.grid(True, alpha=0.3)
    # below the panel: inside, the legend hides the supercritical vacuum points
    axs[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    axs[1].legend(fontsize=6)
    axs[0].set_title("Fig. 2: the linear fundamental against the speed", fontsize=9)
    axs[1].set_title("Near the critical speed (no mode at V = 1)", fontsize=9)
    return ctx.figure(axs, "fig2_linear.png")


def _plan(ctx: Context) -> dict:
    """The fluid level, Fig. 2's speeds and the string elements of this mode."""
    return {"level": 1, "velocities": ctx.pick(V_QUICK, V_FIG2, V_FIG2),
            "elements": ctx.pick((12, 24), (12, 24, 48, 96), (12, 24, 48, 96, 192))}


def _compute(ctx: Context, plan: dict) -> dict:
    """Fig. 2's curves, the quoted frequencies and the supercritical fundamental in air."""
    level, velocities, elements = plan["level"], plan["velocities"], plan["elements"]
    ctx.log(f"linear: Fig. 2 at {len(velocities)} speeds (graded fluid level {level}), the "
            f"supercritical fundamental in air on {elements} string elements")
    speeds = (1.03, 1.05, 1.1)
    done = ctx.map("linear", [(f"{ne} el.", supercritical_row,
                               dict(n_elements=ne, velocities=speeds, level=level))
                              for ne in sorted(elements, reverse=True)]
                   + [("Fig. 2", fig2_curves, dict(velocities=velocities, level=level))])
    c = done["Fig. 2"]
    band = c["band"]
    r = {"c": c, "fl": fluid_text(band),
         "fl_rad": fluid_text(band.with_params(radiation="all")),
         "f103_12": linear_frequency(band.with_params(velocity=1.03))[0],
         "f_vac_exact": float(moving_string_frequencies(1, 1.05)),
         "f_vac_fe": linear_frequency(VacuumString(velocity=1.05))[0]}
    r["rows"] = rows = [done[f"{ne} el."] for ne in elements]
    r["f103"] = {row["n_elements"]: row["F"][1.03] for row in rows}
    return r


def _values(sec: Section, r: dict) -> None:
    """``fig2_F0_air``, ``F_vac_V105_A0``, ``F_air_V103_A0`` and ``pramila_ratio``."""
    c, fl, mu = r["c"], r["fl"], r["c"]["mu"]
    f0_air, f0_vac = _at(c, "F_air", 0.0), _at(c, "F_vacuum_fe", 0.0)
    sec.values["fig2_F0_air"] = Value(
        f0_air, settings(12, fl),
        f"mu = (F_vac/F_air)^2 - 1 = {mu['fe_F0']:.1f} (strip theory {mu['strip']:.1f}); "
        f"the paper's 0.221 needs mu = {MU_PAPER:.1f}, a 1.6 times stronger air loading: "
        "the loading section; converged fluid F = 0.279 (convergence section)")
    f_vac_exact, f_vac_fe = r["f_vac_exact"], r["f_vac_fe"]
    sec.values["F_vac_V105_A0"] = Value(
        f_vac_fe, settings(12),
        f"exact |1 - V^2| = {f_vac_exact:.4f}; the paper's 0.1 is that to one digit; 12 "
        f"elements are {100 * (f_vac_fe / f_vac_exact - 1):+.1f} % off (O(h^2))")
    f103 = r["f103"]
    finest = max(f103)
    stat103 = float(stationary_added_mass_frequency(1, 1.03, mu["fe_F0"]))
    sec.values["F_air_V103_A0"] = Value(
        r["f103_12"], settings(12, fl),
        f"{finest} elements: {f103[finest]:.4f} (incompressible); the stationary added mass "
        f"gives {stat103:.3f} with our mu and no real F with the paper's mu = {MU_PAPER:.1f} "
        f"(divergence "
        f"above V = {np.sqrt(1 + 1 / MU_PAPER):.4f}); the loading that gives the paper's "
        "F(0) = 0.221 gives 0.174 converged in the string (loading section); vacuum "
        "|1 - V^2| = 0.0609")
    f05_air, f05_vac = _at(c, "F_air", 0.5), _at(c, "F_vacuum_fe", 0.5)
    sec.values["pramila_ratio"] = Value(
        f0_air / f0_vac, settings(12, fl),
        "frequencies only: the ratio is 1/sqrt(1 + mu(1 - V^2)), rising to 1 at V = 1 "
        f"({100 * f05_air / f05_vac:.1f} % at V = 0.5); the critical speed stays V = 1 in an "
        "ideal, non-flowing fluid, so that half of Pramila's 15-30 % is not a property of "
        "this model",
        text=f"{100 * f0_air / f0_vac:.1f} % (V = 0)")


def _cell(x):
    return "–" if not np.isfinite(x) else float(x)


def _tables(r: dict) -> list[str]:
    """Fig. 2's curves, why a mode is missing, the added masses, the supercritical F."""
    c, mu = r["c"], r["c"]["mu"]
    table = []
    for i, v in enumerate(c["V"]):
        table.append([f"{v:g}", float(c["F_vacuum_exact"][i]), _cell(c["F_vacuum_fe"][i]),
                      _cell(c["F_air"][i]), _cell(c["F_air_radiation"][i]),
                      _cell(c["zeta_air_radiation"][i]), _cell(c["F_stationary_fe"][i]),
                      _cell(c["F_stationary_paper"][i])])
    tables = [markdown_table(
        ["V", "vacuum exact", "vacuum FE", "air, rigid", "air, radiation", "ζ (radiation)",
         f"stationary μ = {mu['fe_F0']:.1f}", f"stationary μ = {MU_PAPER:.1f}"], table)]
    why = []
    for curve, reasons in c["reasons"].items():
        why += [[curve, vs, reason] for vs, reason in group_reasons(reasons)]
    why.append(["stationary formulas", "V > sqrt(1 + 1/μ)",
                "1 + μ(1 - V²) < 0: a stationary added mass diverges (no real F)"])
    tables.append(markdown_table(["curve", "no mode at V =", "why"], why))
    tables.append(markdown_table(
        ["added mass", "strip ρπb²/4", "sine 2ρbL/π", "FE Rayleigh quotient",
         "FE (F_vac/F_air)² - 1", "[KL09] F(0) = 0.221"],
        [["μ", mu["strip"], mu["sine"], mu["fe_static"], mu["fe_F0"], MU_PAPER]]))
    rows_t = []
    for row in r["rows"]:
        rows_t.append([row["n_elements"], row["n_fluid"]] + [
            (f"{row['F'][v]:.4f}" if row["F"][v] is not None else "lost: " + row["reason"][v])
            for v in (1.03, 1.05, 1.1)])
    tables.append(markdown_table(
        ["string elements", "fluid DOFs (graded L1)", "F(1.03)", "F(1.05)", "F(1.1)"], rows_t))
    return tables


def _text(r: dict) -> list[str]:
    """The section's paragraphs: subcritical air, supercritical air, Pramila."""
    c, fl = r["c"], r["fl"]
    f0_air, f0_vac = _at(c, "F_air", 0.0), _at(c, "F_vacuum_fe", 0.0)
    f103 = r["f103"]
    finest = max(f103)
    q = quote("F_air_V103_A0")
    return [
        f"Air ({fl}; radiation curve: {r['fl_rad']}) lowers the subcritical fundamental to "
        f"F(0) = {f0_air:.4f}, {100 * f0_air / f0_vac:.1f} % of the vacuum value, against the "
        "paper's 'about one fifth'. The stationary-added-mass formula with the FE μ follows "
        "the FE curve below V = 1 (the air is quasi-static, the radiation condition changes F "
        f"by {abs(_at(c, 'F_air_radiation', 0.0) / f0_air - 1):.1e} at V = 0 when it is on).",
        "Above V = 1 the air raises F over the vacuum |1 - V²|, as the paper says, but less: "
        f"F(1.03) = {r['f103_12']:.4f} on 12 elements and {f103[finest]:.4f} on {finest} "
        f"(paper {q.value}). On coarse strings the mode is lost to flutter with a grid-scale FE "
        "mode shortly above V = 1.05; the point of loss moves out with refinement "
        "(last table). A stationary added mass has no real frequency above V = sqrt(1 + 1/μ); "
        "the FE mode survives there because its wavenumber grows and the added mass of a "
        "short wave falls.",
        "Pramila's measurements ([KL09] §1) were on this web (L = 2.4 m, b = 0.47 m, "
        f"m = 17 g/m): frequencies in air {100 * f0_air / f0_vac:.0f} % of vacuum at V = 0 is "
        "inside his 15-30 %; the critical speed, which he also found reduced, stays at V = 1 "
        "here (no mode at V = 1 in air either).",
    ]


def run(ctx: Context) -> Section:
    """Fig. 2 and the linear quotes of §1, §4.3 (``fig2_F0_air``, ``F_air_V103_A0``, ...)."""
    t0 = time.perf_counter()
    plan = _plan(ctx)
    r = _compute(ctx, plan)
    sec = Section("linear", "Fig. 2: the linear fundamental against V, vacuum and air")
    _values(sec, r)
    sec.tables += _tables(r)
    sec.text += _text(r)
    c = r["c"]
    sec.figures.append((_figure(ctx, c, plan["level"]),
                        "Fig. 2: F against V in vacuum (exact, FE 12 el.) and in air (rigid "
                        "walls, radiation on all faces), with the stationary-added-mass "
                        "formula and the paper's quoted points"))
    sec.data["fig2"] = {k: c[k] for k in ("V", "F_vacuum_exact", "F_vacuum_fe", "F_air",
                                          "F_air_radiation", "F_stationary_fe")}
    sec.seconds = time.perf_counter() - t0
    ctx.log(f"linear: done in {sec.seconds:.1f} s")
    return sec
