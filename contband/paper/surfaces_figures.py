"""[KL09] §4.3: the figures of the surfaces section (Figs. 6-9, the surface contours).

:func:`draw` draws them from the :class:`~contband.paper.surfaces_compute.ModelResult` of
each model, computed or re-read from an archive.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from contband.analyses.shapes import deflection_at
from contband.paper.surfaces_compute import ModelResult, continuous_part
from contband.paper.surfaces_plan import AMPLITUDE_MAX, FIG9


# -- figures --------------------------------------------------------------------------------
def draw(results: dict[str, ModelResult], save: Callable[[Any, str], str]) -> list[tuple]:
    """Figs. 6-9 and the surface contours of ``{"vacuum": ..., "air": ...}``.

    ``save(axes, name)`` writes a figure (``ctx.figure``, or ``save_figure`` in a study);
    returns ``[(name, caption), ...]``.
    """
    from contband.plotting import (
        new_axes,
        plot_deflection,
        plot_deflection_map,
        plot_surface_contour,
    )

    labels = [k for k in ("vacuum", "air") if k in results]
    out = [_fig6(results, labels, save), _fig7(results, labels, save),
           _fig8(results, labels, save)]
    for lab in labels:
        out += _fig9_figures(results[lab], save, new_axes, plot_deflection, plot_deflection_map)
    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        if len(results[lab].good) > 1:
            plot_surface_contour(results[lab].good, ax=ax)
        ax.set_title(f"The surface in {lab}: contours of F over speed and amplitude",
                     fontsize=9)
    out.append((save(axes, "surface_contours.png"),
                "The surface: contours of F over (V, A/L) on the primary sheet (each contour "
                "is a Fig. 7 curve); speeds without a backbone are gaps."))
    return out


def _fig6(results, labels, save):
    from contband.plotting import (
        new_axes,
        plot_backbones,
        plot_branch,
        special_handles,
        style_handles,
    )

    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        r = results[lab]
        marks = [(row["V"], row["index"]) for row in r.fig9 if row["source"] == "backbone"]
        plot_backbones(r.good, ax=ax, marks=marks)
        styles = [("backbone from the linear limit (colour: V)", {"ls": "-"}),
                  ("a point of Fig. 9", {"ls": "", "marker": "o", "mfc": "none",
                                          "color": "k"})]
        for br in r.kind("supercritical"):
            if len(br):
                v = br.settings["paper_window"][0]
                plot_branch(br, "F", "amplitude", ax=ax, color="k", lw=1.2, ls="-.",
                            annotate=False)
                entry = (f"V = {v:g}: branch started from the rotating wave",
                         {"ls": "-.", "color": "k"})
                if entry[0] not in [t for t, _ in styles]:
                    styles.append(entry)
                for row in r.fig9:
                    if row.get("branch") == br.name:
                        ax.plot(row["F"], row["A"], "o", mfc="none", color="k", ms=7)
        h, n = style_handles(styles)
        hs, ns = special_handles([b for b in r.kind("supercritical") if len(b)])  # LP, BP
        ax.legend(h + hs, n + ns, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  ncol=2)
        ax.set_title(f"Fig. 6, {lab}: amplitude against frequency at fixed speed", fontsize=9)
    return (save(axes, "fig6_backbones.png"),
            "Fig. 6: backbones A/L(F) at fixed V (colour bar), vacuum and air; circles: the "
            "points of Fig. 9; refused or suspect speeds are not drawn (see the table).")


def _fig7(results, labels, save):
    from contband.plotting import new_axes, plot_level_sets

    axes = np.atleast_1d(new_axes(figsize=(6.5 * len(labels), 4.8), ncols=len(labels)))
    for ax, lab in zip(axes, labels):
        r = results[lab]
        freqs = sorted({f for f, _ in r.plan.fig7})
        direct = [(b.settings["paper_level"], continuous_part(b)) for b in r.kind("fig7")]
        plot_level_sets(r.good, "F", freqs, ax=ax, direct=direct)
        ax.set_title(f"Fig. 7, {lab}: amplitude against speed at fixed frequency", fontsize=9)
    return (save(axes, "fig7_fixed_frequency.png"),
            "Fig. 7: A/L against V at fixed F; lines with dots: level sets of the surface "
            "(joined between neighbouring speeds only), dashed: direct continuation in V at "
            "fixed F, in the same colour.")


def _fig8(results, labels, save):
    from contband.plotting import colorbar, new_axes, plot_level_sets, style_handles, value_colors

    amps = sorted({a for lab in labels for a in results[lab].plan.fig8} | {AMPLITUDE_MAX})
    ax = new_axes(figsize=(8, 5.2))
    cl, sm = value_colors(amps)
    colors = dict(zip(amps, cl))
    for lab, lw in (("air", 2.4), ("vacuum", 0.9)):
        if lab in results:
            plot_level_sets(results[lab].good, "amplitude", amps, ax=ax, label=lab, lw=lw,
                            colors=colors, legend=False,
                            direct=[(b.settings["paper_level"], continuous_part(b))
                                    for b in results[lab].kind("fig8")])
    colorbar(ax, sm, "A/L")
    h, n = style_handles([("air: level set of the surface", {"lw": 2.4, "marker": "."}),
                          ("vacuum: level set of the surface", {"lw": 0.9, "marker": "."}),
                          ("direct continuation in V at fixed A/L (it may fold back in V)",
                           {"ls": "--", "lw": 1.2})])
    ax.legend(h, n, fontsize=7)
    ax.set_title("Fig. 8: frequency against speed at fixed amplitude, air (thick) and "
                 "vacuum (thin)", fontsize=9)
    return (save(ax, "fig8_fixed_amplitude.png"),
            "Fig. 8: F against V at fixed A/L (colour bar), air thick and vacuum thin (level "
            "sets of the surfaces), direct fixed-amplitude continuations dashed; a direct "
            "branch that folds back in V draws a loop.")


def _fig9_figures(r: ModelResult, save, new_axes, plot_deflection, plot_deflection_map):
    """Snapshots (larger amplitude dashed, as in [KL09]) and x-t maps of the Fig. 9 points."""
    lab = r.plan.label
    snaps = new_axes(figsize=(11, 7.5), ncols=2, nrows=2).ravel()
    maps = new_axes(figsize=(15, 6), ncols=4, nrows=2)
    for k, (v, _) in enumerate(FIG9):
        ax = snaps[k]
        mine = [row for row in r.fig9 if row["V"] == v]
        for j, row in enumerate(mine):
            m = maps[j, k]
            if "F" not in row:
                ax.text(0.03, 0.92 - 0.08 * j, f"A/L = {row['A']:g}: no branch",
                        transform=ax.transAxes, fontsize=8)
                m.set_axis_off()
                continue
            br = next(b for b in [*r.surface.branches, *r.directs] if b.name == row["branch"])
            d = deflection_at(br, row["index"])
            plot_deflection(d, ax, style="--" if j else "-", color=f"C{j}",
                            label=f"A/L = {row['A']:g}: F = {d.F:.4f}, span "
                                  f"{d.phase_span:.2f} rad")
            plot_deflection_map(d, m)
            m.set_title(f"V = {v:g}, A/L = {row['A']:g}", fontsize=8)
        ax.set_title(f"({'abcd'[k]}) V = {v:g}", fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    snaps[0].figure.suptitle(f"Fig. 9, {lab}: w(x, t) / max|w| at 8 phases of one period "
                             "(crests moving along x: travelling phase)", fontsize=10)
    maps[0, 0].figure.suptitle(f"Fig. 9, {lab}: w/L over x and t (inclined stripes: "
                               "travelling phase)", fontsize=10)
    return [(save(snaps, f"fig9_{lab}.png"),
             f"Fig. 9, {lab}: deflection snapshots over one period at V = 0, 0.6, 0.99 "
             "(A/L = 0.01 dashed, ~0 solid) and 1.4 (0.01 dashed, 0.0078 solid)."),
            (save(maps, f"fig9map_{lab}.png"),
             f"Fig. 9, {lab}: w(x, t) as x-t maps; a standing wave has vertical stripes, a "
             "travelling phase inclined ones.")]

