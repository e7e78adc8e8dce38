"""Plots of amplitude--frequency--velocity surfaces ([KL09] Figs. 6--9).

Backbones coloured by speed, frequency and amplitude levels, contours, deflections and
level sets.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from contband import quantities
from contband._core.errors import ParameterError
from contband.plotting.branches import _figure, check_plot_path


def _branch_xy(branch, x, y):
    if hasattr(branch, "columns"):
        return np.asarray(branch.columns[x]), np.asarray(branch.columns[y])
    return branch.column(x), branch.column(y)


def value_colors(values, cmap: str = "viridis"):
    """``(colour of each value, ScalarMappable)``: one colour map over ``values``.

    Where many curves share a panel their colour says their value; the mappable is for
    :func:`colorbar`.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    v = np.asarray(list(values), dtype=float)
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    cm = colormaps[cmap]
    # the top of viridis is a pale yellow, hard to see on white: stop at 90 %
    colors = [cm(0.9 * norm(x)) for x in v]
    from matplotlib.colors import ListedColormap

    sm = ScalarMappable(norm=norm, cmap=ListedColormap(cm(np.linspace(0, 0.9, 256))))
    return colors, sm


def colorbar(ax, mappable, label: str):
    """A colour bar beside ``ax`` for a :func:`value_colors` mappable."""
    return ax.figure.colorbar(mappable, ax=ax, label=label)


def style_handles(entries) -> tuple[list, list]:
    """Legend proxies ``[(text, line options)]``: explain line styles, not single curves."""
    return [Line2D([], [], **{"color": "0.3", **opts}) for _, opts in entries], \
        [t for t, _ in entries]


def _runs(v: np.ndarray, neighbours: np.ndarray) -> list[np.ndarray]:
    """Index runs of consecutive points joined by ``neighbours[i]`` (point i to i + 1)."""
    runs, cur = [], [0]
    for i, ok in enumerate(neighbours):
        if ok:
            cur.append(i + 1)
        else:
            runs.append(np.array(cur))
            cur = [i + 1]
    runs.append(np.array(cur))
    return runs if v.size else []


def _meta(surface) -> dict:
    """The model metadata of a surface (for axis labels): of its first branch."""
    for b in surface.branches:
        meta = (getattr(b, "settings", {}) or {}).get("system")
        if meta:
            return meta
    return surface.settings.get("model") or {}


def plot_backbones(surface, ax=None, marks=(), every: int = 1, colorbar_label: str = "V",
                   **kwargs):
    """Fig. 6: A/L against F for every velocity of a surface, coloured by V (colour bar).

    ``marks`` are ``(V, point index)`` pairs drawn as circles (the points of Fig. 9).
    ``every`` is kept for compatibility (the colour bar replaces a legend per speed).
    Returns the axes.
    """
    fig, ax = _figure(ax)
    speeds = [(v, br) for v, br in zip(surface.velocities, surface.branches) if len(br)]
    colors, sm = value_colors([v for v, _ in speeds])
    for (_, br), c in zip(speeds, colors):
        f, a = _branch_xy(br, "F", "amplitude")
        n = surface.window_length(br)  # up to where it first leaves the amplitude window
        ax.plot(f[:n], a[:n], color=c, **kwargs)
    for v, idx in marks:
        br = surface.branch(v)
        f, a = _branch_xy(br, "F", "amplitude")
        ax.plot(f[idx], a[idx], "o", mfc="none", color="k", ms=7)
    if speeds:
        colorbar(ax, sm, colorbar_label)
    ax.set_xlabel(quantities.label("F", _meta(surface)))
    ax.set_ylabel(quantities.label("amplitude", _meta(surface)))
    ax.grid(True, alpha=0.3)
    return ax


def plot_frequency_levels(surface, frequencies, ax=None, direct=(), **kwargs):
    """Fig. 7: A/L against V at fixed F, the level sets of F on the surface.

    As :func:`plot_level_sets` (``key="F"``); ``direct`` is a list of branches continued
    in V at fixed frequency (drawn dashed, black).
    """
    ax = plot_level_sets(surface, "F", frequencies, ax=ax, **kwargs)
    for br in direct:
        v, a = _branch_xy(br, "lam", "amplitude")
        ax.plot(v, a, "--", color="k", lw=0.8)
    return ax


def plot_amplitude_levels(surfaces, amplitudes, ax=None, direct=()):
    """Fig. 8: F against V at fixed A/L, for one or more surfaces.

    ``surfaces`` is a list of ``(surface, style)`` with ``style`` a dict of line options
    and a ``"label"`` (e.g. air thick, vacuum thin, as in [KL09]). ``direct``: branches
    continued in V at fixed amplitude, drawn dashed.
    """
    fig, ax = _figure(ax)
    for surf, style in surfaces:
        style = dict(style)
        name = style.pop("label", "")
        plot_level_sets(surf, "amplitude", amplitudes, ax=ax, label=name, **style)
    for br in direct:
        v, f = _branch_xy(br, "lam", "F")
        ax.plot(v, f, "--", color="k", lw=0.8)
    return ax


def plot_surface_3d(surface, fig=None):
    """The surface as its backbones in (V, F, A/L) space (a 3-D view). Returns the axes."""
    fig = fig or Figure(figsize=(6.5, 5))
    ax = fig.add_subplot(projection="3d")
    for v, br in zip(surface.velocities, surface.branches):
        if len(br) == 0:
            continue
        f, a = _branch_xy(br, "F", "amplitude")
        n = surface.window_length(br)
        ax.plot(np.full(n, v), f[:n], a[:n], color="tab:blue", lw=1)
    ax.set_xlabel("V")
    ax.set_ylabel("F")
    ax.set_zlabel("A/L")
    return ax


def plot_surface_contour(surface, ax=None, n_amplitudes: int = 60, levels=12):
    """Contours of F over (V, A/L) on the primary sheet (each contour is a Fig. 7 curve).

    The sub- and supercritical speeds are contoured apart (no contour is interpolated
    across the critical speed V = 1, where every F vanishes), with the same levels.
    """
    fig, ax = _figure(ax)
    a1 = surface.settings.get("amplitude_range", [0.0, 0.01])[1]
    amps = np.linspace(0.0, a1, n_amplitudes)
    f = np.asarray(surface.sheet(amps), float)
    v = np.asarray(surface.velocities, float)
    if np.isscalar(levels) or isinstance(levels, int):
        from matplotlib.ticker import MaxNLocator

        finite = f[np.isfinite(f)]
        levels = MaxNLocator(int(levels) + 1).tick_values(finite.min(), finite.max())
    cs = None
    for side in (v < 1.0, v > 1.0):
        if side.sum() < 2:
            continue  # one speed on this side: nothing to contour between
        cs = ax.contourf(v[side], amps, f[side].T, levels=levels, cmap="viridis")
        lines = ax.contour(v[side], amps, f[side].T, levels=levels, colors="k",
                           linewidths=0.5)
        ax.clabel(lines, fontsize=6, fmt="%.2g")
    if cs is not None:
        ax.figure.colorbar(cs, ax=ax, label="F")
    ax.set_xlim(v.min(), v.max())
    ax.set_xlabel("V")
    ax.set_ylabel("A/L")
    return ax


def plot_deflection(deflection, ax=None, n_snapshots: int = 8, style: str = "-",
                    color=None, label: str | None = None, normalize: bool = True):
    """Snapshots of w(x, t) at ``n_snapshots`` phases over one period (Fig. 9).

    A standing wave shows a fixed node pattern; a travelling one (phase varying along
    the span) shows crests moving along x from snapshot to snapshot. ``normalize``
    divides by the span maximum, so that shapes of different amplitudes compare.
    """
    fig, ax = _figure(ax)
    d = deflection
    scale = d.amplitude_span if normalize and d.amplitude_span > 0 else 1.0
    idx = np.linspace(0, d.tau.size, n_snapshots, endpoint=False).astype(int)
    for j, i in enumerate(idx):
        ax.plot(d.x, d.w[i] / scale, style, color=color, lw=1,
                alpha=0.35 + 0.65 * (j + 1) / len(idx), label=label if j == 0 else None)
    ax.set_xlabel("x/L")
    ax.set_ylabel("w / max|w|" if scale != 1.0 else "w/L")
    ax.grid(True, alpha=0.3)
    return ax


def deflection_grid(deflection, nx: int = 241, nt: int = 181):
    """``(x, t/T, w)`` of a deflection on a fine regular grid for an image.

    Linear in x between the FE nodes (the string's shape functions) and periodic-linear
    in t between the time samples; an image of it has no interpolation artefacts (the
    Gouraud triangles of a coarse ``pcolormesh`` draw bands).
    """
    d = deflection
    x = np.linspace(float(d.x[0]), float(d.x[-1]), nx)
    t = np.linspace(0.0, 1.0, nt)
    tau = np.append(d.tau, 2 * np.pi) / (2 * np.pi)
    w = np.vstack([d.w, d.w[:1]])
    wx = np.array([np.interp(x, d.x, row) for row in w])  # (n_tau + 1, nx)
    wt = np.array([np.interp(t, tau, col) for col in wx.T]).T
    return x, t, wt


def plot_deflection_map(deflection, ax=None):
    """w(x, t)/L as an x-t map over one period: inclined stripes are travelling waves."""
    fig, ax = _figure(ax)
    x, t, w = deflection_grid(deflection)
    lim = float(np.max(np.abs(w))) or 1.0
    im = ax.imshow(w, origin="lower", aspect="auto", extent=(x[0], x[-1], t[0], t[-1]),
                   cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="bilinear")
    ax.figure.colorbar(im, ax=ax, label="w/L")
    ax.set_xlabel("x/L")
    ax.set_ylabel("t/T")
    return ax


def save_surface_plot(surface, path, title: str = "", parameter: str = "V"):
    """Draw a surface (backbones over a parameter) as a surface and write the figure.

    Left: every backbone, A/L against F, coloured by its parameter value (colour bar);
    right, with three or more backbones: contours of F over (parameter, A/L) on the
    primary sheet. Returns the path.
    """
    path = check_plot_path(path)
    many = sum(1 for b in surface.branches if len(b)) >= 3
    fig = Figure(figsize=(12.5 if many else 6.5, 4.8))
    axs = np.atleast_1d(fig.subplots(1, 2 if many else 1))
    plot_backbones(surface, ax=axs[0], colorbar_label=parameter)
    axs[0].set_title(f"{title}: backbones at fixed {parameter}".strip(": "), fontsize=9)
    if many:
        try:
            plot_surface_contour(surface, ax=axs[1])
            axs[1].set_xlabel(parameter)
            axs[1].set_title("F over the parameter and the amplitude (primary sheet)",
                             fontsize=9)
        except (ValueError, KeyError, ParameterError):  # no common amplitude window
            axs[1].set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


# -- level sets joined between neighbouring speeds only (used by contband.paper.surfaces) -----
def plot_level_sets(surface, key: str, values, ax=None, direct=(), label: str = "",
                    colors=None, legend: bool = True, **line):
    """Level sets of a surface against V: Fig. 7 (``key="F"``) or Fig. 8 (``key="amplitude"``).

    Fig. 7 draws A/L against V at fixed F, Fig. 8 F against V at fixed A/L. The first
    crossing of each backbone (from the linear limit) is a point of the curve; two points
    are joined only when their speeds are neighbours among the surface's backbones (a
    backbone in between without a crossing leaves a gap) and lie on the same side of the
    critical speed V = 1 (the sub- and supercritical curves are separate). A point joined
    to no neighbour is not drawn (its value is in the report's tables), nor are further
    crossings of backbones that fold back. ``direct`` holds ``(level, branch)`` pairs,
    branches continued in V at that fixed level, drawn dashed in the level's colour.
    ``colors`` maps each value to a colour (default: a colour map over the values, with
    a colour bar when there are more than four, else a legend entry per value drawn, as
    a level set or only directly); ``label`` prefixes the legend entries
    (e.g. "air"); ``line`` styles the level-set lines (e.g. ``lw``); ``legend`` adds a
    legend of the line styles. Returns the axes.
    """
    fig, ax = _figure(ax)
    other = "amplitude" if key == "F" else "F"
    name = "F" if key == "F" else "A/L"
    speeds = np.array([v for v, b in zip(surface.velocities, surface.branches) if len(b)],
                      float)
    values = list(values)
    own = colors is None
    if own:
        cl, sm = value_colors(values)
        colors = dict(zip(values, cl))
    lw = float(line.pop("lw", 1.5))
    many = own and len(values) > 4
    named = set()  # the values with a legend entry
    for value in values:
        color = colors[value]
        lev = surface.frequency_level(value) if key == "F" else surface.amplitude_level(value)
        v, y = lev.primary()
        if v.size:
            pos = np.searchsorted(speeds, v)
            joined = (np.diff(pos) == 1) & (np.sign(v[1:] - 1.0) == np.sign(v[:-1] - 1.0))
            first = True
            for run in _runs(v, joined):
                if run.size < 2:
                    continue  # an isolated crossing: no curve to draw
                ax.plot(v[run], y[run], "-", marker=".", ms=4, color=color, lw=lw,
                        label=(None if many or not first
                               else f"{label} {name} = {value:g}".strip()), **line)
                first = False
                named.add(value)
    swatches = []  # a value drawn only directly: its colour in the legend (a patch, no style)
    for value, br in direct:
        if len(br) == 0:
            continue
        v, y = _branch_xy(br, "lam", other)
        ax.plot(v, y, "--", color=colors.get(value, "k"), lw=max(0.8, 0.6 * lw))
        if not many and value in colors and value not in named:
            from matplotlib.patches import Patch

            named.add(value)
            swatches.append(Patch(color=colors[value],
                                  label=f"{label} {name} = {value:g} (direct only)".strip()))
    if many:
        colorbar(ax, sm, name)
    ax.set_xlabel("V")
    ax.set_ylabel(quantities.label(other, _meta(surface)))
    ax.grid(True, alpha=0.3)
    if legend:
        styles = [("level set of the surface (dots: its backbones)",
                   {"ls": "-", "marker": ".", "lw": lw})]
        if any(len(b) for _, b in direct):
            styles.append(("direct continuation in V", {"ls": "--", "lw": max(0.8, 0.6 * lw)}))
        h, n = style_handles(styles)
        h0, n0 = ax.get_legend_handles_labels()
        ax.legend(h0 + swatches + h, n0 + [p.get_label() for p in swatches] + n, fontsize=7,
                  ncol=2)
    return ax


