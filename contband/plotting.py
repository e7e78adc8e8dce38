"""Plots of branches; the only module of the package that imports matplotlib.

Curves are drawn through every computed point with a piecewise cubic Hermite
interpolant (PCHIP) of each coordinate against the chord length: it is smooth (no
visible kinks between the points), passes exactly through every point, and never
overshoots between two points, so a fold drawn is a fold computed (folds and other
special points are located points of the branch). With a ``stable`` column, stable
parts are solid and unstable ones dashed, with both in the legend. Special points
(LP fold, BP branch point, CP cusp, PD period doubling, NS Neimark-Sacker) are marked
and labelled. Axis labels and titles use :mod:`contband.quantities`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from scipy.interpolate import PchipInterpolator

from contband import quantities
from contband._core.errors import ParameterError, PathError

MARKERS = {"LP": ("o", "tab:red"), "BP": ("s", "tab:green"), "CP": ("*", "tab:brown"),
           "PD": ("D", "tab:purple"), "NS": ("^", "tab:orange")}
#: Sub-samples per segment between two computed points.
SUBSAMPLES = 12
#: File types :func:`save_plot` writes.
FORMATS = (".png", ".pdf", ".svg")


def check_plot_path(path) -> Path:
    """Refuse a plot path that cannot be written, before any computation.

    Raises
    ------
    PathError
        If the extension is not one of :data:`FORMATS`, the path is a directory, or its
        directory does not exist or is not writable.
    """
    import os

    p = Path(path)
    if p.is_dir():
        raise PathError(f"--plot {path}: is a directory; give a file name such as "
                        f"{p / 'plot.png'}")
    if p.suffix.lower() not in FORMATS:
        raise PathError(f"--plot {path}: the extension must be one of "
                        f"{', '.join(FORMATS)}, got {p.suffix or '(none)'!r}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise PathError(f"--plot {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise PathError(f"--plot {path}: the directory {parent} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise PathError(f"--plot {path}: the file exists and is not writable")
    return p


def _col(branch, key):
    if hasattr(branch, "columns"):
        if key not in branch.columns:
            raise KeyError(key)
        return np.asarray(branch.columns[key], dtype=float), list(branch.labels)
    return branch.column(key).astype(float), [p.label for p in branch.points]


def _has(branch, key) -> bool:
    if hasattr(branch, "columns"):
        return key in branch.columns
    return bool(branch.points) and (key in branch.points[0].data or key in ("lam", "s"))


def smooth(xs: np.ndarray, ys: np.ndarray, n: int = SUBSAMPLES):
    """Dense ``(x, y, segment)`` through the points: PCHIP of x and y against chord length.

    ``segment[k]`` is the index ``i`` of the interval ``[i, i + 1]`` that dense sample
    ``k`` lies in. Non-finite points split the curve (they are skipped).
    """
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(xs) & np.isfinite(ys)
    if ok.sum() < 3:
        return xs, ys, np.arange(xs.size)
    idx = np.flatnonzero(ok)
    x, y = xs[idx], ys[idx]
    # chord length in axis-normalized coordinates: the curve's own geometry
    span = [max(np.ptp(v), 1e-300) for v in (x, y)]
    d = np.hypot(np.diff(x) / span[0], np.diff(y) / span[1])
    keep = np.concatenate(([True], d > 0))
    x, y, idx = x[keep], y[keep], idx[keep]
    if x.size < 3:
        return xs, ys, np.arange(xs.size)
    t = np.concatenate(([0.0], np.cumsum(d[d > 0])))
    tt = np.concatenate([np.linspace(t[i], t[i + 1], n, endpoint=False)
                         for i in range(t.size - 1)] + [t[-1:]])
    seg = np.minimum(np.searchsorted(t, tt, side="right") - 1, t.size - 2)
    return PchipInterpolator(t, x)(tt), PchipInterpolator(t, y)(tt), idx[seg]


def plot_branch(branch, x: str = "F", y: str = "amplitude", ax=None, label: str | None = None,
                annotate: bool = True, **kwargs):
    """Draw ``y`` against ``x`` for a :class:`Branch` or a loaded ``BranchTable``.

    Parameters
    ----------
    branch
        A branch or a table of :func:`contband.load`.
    x, y
        Column names (``"lam"`` is the continuation parameter).
    ax
        Matplotlib axes (default: a new figure).
    label
        Legend entry (default: the branch name).
    annotate
        Write the label of each special point beside its marker (off where several
        curves share a panel: the markers are then explained by :func:`special_legend`).
    **kwargs
        Passed to the line (e.g. ``color``).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with axis labels from :func:`contband.quantities.label`.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4.5))
    xs, labels = _col(branch, x)
    ys, _ = _col(branch, y)
    try:
        stable, _ = _col(branch, "stable")
    except (KeyError, ParameterError):  # a table lacks it / a branch without stability
        stable = None
    name = label if label is not None else getattr(branch, "name", None)
    dx, dy, seg = smooth(xs, ys)
    if stable is None or np.all(np.isnan(stable)):
        (line,) = ax.plot(dx, dy, label=name, **kwargs)
    else:
        # an interval is unstable when either end is (the switch is at a located point)
        bad = (stable[:-1] < 0.5) | (stable[1:] < 0.5)
        unstable = np.append(bad, bad[-1:])[seg]
        solid = np.where(~unstable, dy, np.nan)
        dashed = np.where(unstable, dy, np.nan)
        # repeat the boundary samples so that solid and dashed parts meet
        edge = np.flatnonzero(np.diff(unstable.astype(int)) != 0)
        dashed[edge] = dy[edge]
        solid[edge + 1] = dy[edge + 1]
        (line,) = ax.plot(dx, solid, label=name, **kwargs)
        ax.plot(dx, dashed, "--", color=line.get_color())
    for i, lb in enumerate(labels):
        if lb in MARKERS and np.isfinite(xs[i]) and np.isfinite(ys[i]):
            m, c = MARKERS[lb]
            ax.plot(xs[i], ys[i], m, color=c, ms=7, mfc="none", mew=1.5)
            if annotate:
                ax.annotate(lb, (xs[i], ys[i]), textcoords="offset points", xytext=(5, 5),
                            fontsize=8, color=c)
    settings = getattr(branch, "settings", {}) or {}
    meta = settings.get("system", {})
    par = quantities.continued(settings)
    ax.set_xlabel(quantities.label(par if x == "lam" and par else x, meta))
    ax.set_ylabel(quantities.label(par if y == "lam" and par else y, meta))
    ax.grid(True, alpha=0.3)
    return ax


#: Legend text of the special-point markers.
MARKER_NAMES = {"LP": "LP fold", "BP": "BP branch point", "CP": "CP cusp",
                "PD": "PD period doubling", "NS": "NS Neimark-Sacker"}


def special_handles(branches) -> tuple[list, list]:
    """Legend handles and texts of the special-point markers that ``branches`` carry."""
    shown = set()
    for b in branches:
        labels = b.labels if hasattr(b, "labels") else [p.label for p in b.points]
        shown |= set(labels) & set(MARKERS)
    handles, names = [], []
    for lb in sorted(shown):
        m, c = MARKERS[lb]
        handles.append(Line2D([], [], marker=m, color=c, ls="", mfc="none", mew=1.5))
        names.append(MARKER_NAMES[lb])
    return handles, names


def special_legend(ax, branches, fontsize: int = 8, **kwargs) -> None:
    """The axes' legend plus one entry per special-point marker drawn (LP, BP, ...)."""
    handles, names = ax.get_legend_handles_labels()
    h, n = special_handles(branches)
    ax.legend(handles + h, names + n, fontsize=fontsize, **kwargs)


def _legend(ax, branches, stability: bool) -> None:
    handles, names = ax.get_legend_handles_labels()
    if len(branches) < 2:
        handles, names = [], []
    if stability:
        handles += [Line2D([], [], color="0.3"), Line2D([], [], color="0.3", ls="--")]
        names += ["stable", "unstable"]
    h, n = special_handles(branches)
    handles, names = handles + h, names + n
    if handles:
        ax.legend(handles, names, fontsize=8)


def save_plot(branches, path, x: str = "F", y: str = "amplitude", title: str | None = None):
    """Plot one or more branches and write the figure (PNG, PDF or SVG; no GUI needed).

    Parameters
    ----------
    branches
        A :class:`Branch` or table, or a list of them.
    path
        Output file; checked by :func:`check_plot_path`.
    x, y
        Column names, as for :func:`plot_branch`.
    title
        Figure title (default: the analysis, model and velocity of the first branch).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = check_plot_path(path)
    branches = list(branches) if isinstance(branches, (list, tuple)) else [branches]
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    for b in branches:
        plot_branch(b, x, y, ax=ax)
    settings = getattr(branches[0], "settings", {}) or {}
    if title is None:
        title = quantities.title(settings.get("analysis", "branch"), settings.get("system"),
                                 quantities.continued(settings))
    ax.set_title(title)
    stability = any(_has(b, "stable") and not np.all(np.isnan(_col(b, "stable")[0]))
                    for b in branches)
    _legend(ax, branches, stability)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


# -- amplitude--frequency--velocity surfaces ([KL09] Figs. 6--9) --------------------------------
def _figure(ax, figsize=(6, 4.5)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize)
    return fig, fig.subplots()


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


def save_figure(fig, path, dpi: int = 120):
    """Write a Figure (from these functions' ``ax.figure``) as PNG; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path


def new_axes(figsize=(6, 4.5), ncols: int = 1, nrows: int = 1):
    """A new Figure's axes (an array when ``ncols * nrows > 1``), for custom figures.

    Modules that draw their own figures (e.g. :mod:`contband.paper`) get their axes here
    and write them with :func:`save_figure`, so that matplotlib stays in this module.
    """
    fig = Figure(figsize=figsize)
    return fig.subplots(nrows, ncols)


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


# -- checks of a drawn figure (the tests use them on every figure of the reproduction) ----------
def _style(line) -> tuple:
    ls = line.get_linestyle()
    return ("None" if ls in ("None", "", " ", "none") else ls, str(line.get_marker()))


def _reversals(ax, x: np.ndarray, y: np.ndarray, cos_max: float = -0.9,
               share: float = 0.03) -> int:
    """How often a drawn line goes out and straight back (a zigzag, points out of order).

    In the axes' display coordinates (log axes included): two consecutive segments,
    each longer than ``share`` of the axes' diagonal, at an angle above ~155 degrees
    (cosine below ``cos_max``). A continuation branch turns at a fold over many short
    steps, never like that.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return 0
    ax.get_xlim(), ax.get_ylim()  # the limits (autoscaled) before transforming
    bbox = ax.get_window_extent()
    diag = float(np.hypot(bbox.width, bbox.height)) or 1.0
    count = 0
    for run in _runs(np.arange(ok.size)[ok], np.diff(np.arange(ok.size)[ok]) == 1):
        if run.size < 3:
            continue
        p = ax.transData.transform(np.column_stack([x, y])[ok][run]) / diag
        d = np.diff(p, axis=0)
        n = np.hypot(d[:, 0], d[:, 1])
        long = (n[:-1] > share) & (n[1:] > share)
        cos = np.einsum("ij,ij->i", d[:-1], d[1:]) / np.maximum(n[:-1] * n[1:], 1e-300)
        count += int(np.sum(long & (cos < cos_max)))
    return count


def figure_problems(fig) -> list[str]:
    """What a reader would stumble over in a drawn Figure, as lines of text (empty: none).

    Per axes with curves: a title (in words: no ``snake_case`` keys), both axis labels;
    every curve with finite points; no line with an isolated finite point between gaps
    (a stray point) and none that turns straight back on itself over long segments (a
    zigzag: points joined out of order); every line style drawn (line style and marker)
    explained by a legend
    entry of the same style (of the axes or of the figure), unless the axes has a single
    style; every colour of a curve named by a legend entry of that colour, unless the
    axes has a single colour or the figure a colour bar (the colours then say a value).
    Colour bars and images are exempt.
    """
    import re

    from matplotlib.colors import to_hex

    out = []
    for k, ax in enumerate(fig.axes):
        lines = [ln for ln in ax.get_lines() if len(np.atleast_1d(ln.get_xdata()))]
        if not lines and not ax.images and not ax.collections:
            continue
        if ax.get_label() == "<colorbar>":
            continue
        where = f"axes {k} ({ax.get_title()[:40]!r})"
        title = ax.get_title() or (fig._suptitle.get_text() if fig._suptitle else "")
        if not title:
            out.append(f"{where}: no title")
        elif re.search(r"\b[a-z]+_[a-z_]+\b", title) or re.search(r"\bFig\d", title):
            out.append(f"{where}: title reads like a key: {title!r}")
        if not ax.get_xlabel() or not ax.get_ylabel():
            out.append(f"{where}: an axis label is missing")
        styles = set()
        for ln in lines:
            x = np.asarray(ln.get_xdata(), float)
            y = np.asarray(ln.get_ydata(), float)
            ok = np.isfinite(x) & np.isfinite(y)
            if not ok.any():
                out.append(f"{where}: a curve without finite points")
                continue
            st = _style(ln)
            if st[0] != "None" and ok.size > 1:
                pad = np.concatenate(([False], ok, [False]))
                lonely = ok & ~pad[:-2] & ~pad[2:]
                if lonely.any():
                    out.append(f"{where}: a line has {int(lonely.sum())} isolated point(s)")
                zig = _reversals(ax, x, y)
                if zig:
                    out.append(f"{where}: a line turns back on itself {zig} time(s) "
                               "(points joined out of order?)")
            styles.add(st)
        legends = [lg for lg in [ax.get_legend(), *fig.legends] if lg is not None]
        colours = {to_hex(ln.get_color()) for ln in lines
                   if np.isfinite(np.asarray(ln.get_ydata(), float)).any()}
        bars = any(a.get_label() == "<colorbar>" for a in fig.axes)
        if len(colours) > 1 and not bars:
            named = {to_hex(c) for lg in legends for h in lg.legend_handles
                     for c in ([h.get_color()] if hasattr(h, "get_marker")
                               else [h.get_facecolor()] if hasattr(h, "get_facecolor")
                               else [])}
            if colours - named:
                out.append(f"{where}: colours without a legend entry or colour bar: "
                           f"{sorted(colours - named)}")
        if len(styles) > 1:
            if not legends:
                out.append(f"{where}: {len(styles)} line styles and no legend")
                continue
            shown = {_style(h) for lg in legends for h in lg.legend_handles
                     if hasattr(h, "get_marker")}
            missing = styles - shown
            if missing:
                out.append(f"{where}: line styles without a legend entry: {sorted(missing)}")
    return out
