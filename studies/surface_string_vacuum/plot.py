"""Figs. 6-9 from ``output/surface_<label>.h5`` (written by run.py); reads only the archive.

Writes ``output/fig6_<label>.png`` (backbones, Fig. 9 points marked), ``fig7_<label>.png``
(A/L against V at fixed F: level sets, direct continuations dashed), ``fig8_<label>.png``
(F against V at fixed A/L; a reference surface, e.g. vacuum, in thin lines),
``fig9_<label>.png`` (deflection snapshots over one period, normalised) and
``fig9map_<label>.png`` (x-t maps), ``surface_<label>.png`` (contours of F over V, A/L),
and prints the comparisons and the Fig. 9 table recomputed from the archive.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib

from matplotlib.figure import Figure

import contband as cb
from contband.analyses.shapes import deflection_at
from contband.analyses.surface import Surface, compare_level
from contband.plotting import (
    plot_amplitude_levels,
    plot_backbones,
    plot_deflection,
    plot_deflection_map,
    plot_frequency_levels,
    plot_surface_contour,
    save_figure,
)

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "output"


def _run_module():
    spec = importlib.util.spec_from_file_location("surface_string_vacuum_run", HERE / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RUN = _run_module()


def main(label="vacuum", reference=None, out=OUT):
    """Draw every figure of surface ``label`` (``reference``: thin-line surface of Fig. 8)."""
    out = pathlib.Path(out)
    tables = cb.load(out / f"surface_{label}.h5")
    surf = RUN.plausible(Surface.from_tables(tables, label))
    ref = RUN.plausible(Surface.from_tables(tables, reference)) if reference else None
    fig7 = [t for n, t in tables.items() if n.startswith(f"{label}:fig7:")]
    fig8 = [t for n, t in tables.items() if n.startswith(f"{label}:fig8:")]
    freqs = sorted({t.settings["fig7_frequency"] for t in fig7}) or surf.settings["frequencies"]
    amps = sorted({t.settings["fig8_amplitude"] for t in fig8}) or [
        surf.settings["amplitude_range"][1]]
    points = RUN.fig9_points(surf, fig8)
    shapes = [(v, a, src, deflection_at(br, i) if br is not None else None)
              for v, a, src, br, i in points]
    written = []
    marks = [(v, i) for v, _, src, _, i in points if src == "surface"]
    ax = plot_backbones(surf, marks=marks, every=max(1, len(surf) // 10))
    ax.set_title(f"Fig. 6 ({label}): A/L against F; o: points of Fig. 9")
    written.append(save_figure(ax.figure, out / f"fig6_{label}.png"))
    if freqs:
        ax = plot_frequency_levels(surf, freqs, direct=fig7)
        ax.set_title(f"Fig. 7 ({label}): A/L against V at fixed F (dashed: direct)")
        written.append(save_figure(ax.figure, out / f"fig7_{label}.png"))
    style = [(surf, {"label": label, "lw": 2.2})]
    if ref is not None:
        style.append((ref, {"label": reference, "lw": 0.8}))
    ax = plot_amplitude_levels(style, amps, direct=fig8)
    ax.set_title(f"Fig. 8: F against V at fixed A/L (thick: {label}"
                 + (f", thin: {reference})" if ref is not None else ")"))
    written.append(save_figure(ax.figure, out / f"fig8_{label}.png"))
    written += fig9_figures(shapes, label, out)
    if len(surf) > 2:
        ax = plot_surface_contour(surf)
        ax.set_title(f"F over (V, A/L), {label}")
        written.append(save_figure(ax.figure, out / f"surface_{label}.png"))
    print_tables(surf, fig7, fig8, shapes)
    for w in written:
        print(f"wrote {w}")
    return written


def fig9_figures(shapes, label, out) -> list:
    """Snapshots (larger amplitude dashed, as in [KL09]) and x-t maps of the Fig. 9 points."""
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2).ravel()
    fig_m = Figure(figsize=(14, 6))
    maps = fig_m.subplots(2, 4)
    for k, (v, _) in enumerate(RUN.FIG9):
        ax = axes[k]
        mine = [s for s in shapes if s[0] == v]
        for j, (_, a, src, d) in enumerate(mine):
            if d is None:
                ax.text(0.05, 0.9 - 0.08 * j, f"A/L = {a:g}: no branch", transform=ax.transAxes)
                maps[j, k].set_axis_off()
                continue
            plot_deflection(d, ax, style="--" if j else "-", color=f"C{j}",
                            label=f"A/L = {a:g}: F = {d.F:.4f}, span {d.phase_span:.2f} rad"
                                  + ("" if src == "surface" else " (fixed-A branch)"))
            plot_deflection_map(d, maps[j, k])
            maps[j, k].set_title(f"V = {v:g}, A/L = {a:g}", fontsize=9)
        ax.set_title(f"({'abcd'[k]}) V = {v:g}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"Fig. 9 ({label}): w(x, t) / max|w| at 8 phases of one period")
    fig_m.suptitle(f"Fig. 9 ({label}): w/L over x and t (inclined stripes: travelling phase)")
    return [save_figure(fig, out / f"fig9_{label}.png"),
            save_figure(fig_m, out / f"fig9map_{label}.png")]


def print_tables(surf, fig7, fig8, shapes) -> None:
    """The comparisons and the Fig. 9 table, from the archive."""
    for name, direct, key, col in (("Fig. 7", fig7, "fig7_frequency", "amplitude"),
                                   ("Fig. 8", fig8, "fig8_amplitude", "F")):
        for t in direct:
            value = t.settings[key]
            level = (surf.frequency_level(value) if col == "amplitude"
                     else surf.amplitude_level(value))
            rows = compare_level(level, t, col)
            if rows.size:
                print(f"{name} level {value:g} ({t.name}), direct vs level set: "
                      + "; ".join(RUN.agreement(rows)))
    print("Fig. 9: V, A/L, F, phase span [rad], mid-span A/L, span-max A/L (ratio) [source]")
    for v, a, src, d in shapes:
        if d is None:
            print(f"  V = {v:4.2f} A/L = {a:<7g} no branch")
        else:
            print(f"  V = {v:4.2f} A/L = {a:<7g} F = {d.F:.5f} span {d.phase_span:.4f} "
                  f"mid {d.amplitude_mid:.6f} max {d.amplitude_span:.6f} "
                  f"({d.amplitude_span / d.amplitude_mid:.3f}) [{src}]")


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
