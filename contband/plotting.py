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
                **kwargs):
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
            ax.annotate(lb, (xs[i], ys[i]), textcoords="offset points", xytext=(5, 5),
                        fontsize=8, color=c)
    settings = getattr(branch, "settings", {}) or {}
    meta = settings.get("system", {})
    par = quantities.continued(settings)
    ax.set_xlabel(quantities.label(par if x == "lam" and par else x, meta))
    ax.set_ylabel(quantities.label(par if y == "lam" and par else y, meta))
    ax.grid(True, alpha=0.3)
    return ax


def _legend(ax, branches, stability: bool) -> None:
    handles, names = ax.get_legend_handles_labels()
    if len(branches) < 2:
        handles, names = [], []
    if stability:
        handles += [Line2D([], [], color="0.3"), Line2D([], [], color="0.3", ls="--")]
        names += ["stable", "unstable"]
    shown = {lb for b in branches for lb in _col(b, "amplitude")[1]} & set(MARKERS)
    for lb in sorted(shown):
        m, c = MARKERS[lb]
        handles.append(Line2D([], [], marker=m, color=c, ls="", mfc="none", mew=1.5))
        names.append({"LP": "LP fold", "BP": "BP branch point", "CP": "CP cusp",
                      "PD": "PD period doubling", "NS": "NS Neimark-Sacker"}[lb])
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


def _broken(v, y, jump: float):
    """``(v, y)`` with NaN inserted where ``|dy| > jump``: no line across separate curves."""
    v, y = np.asarray(v, float), np.asarray(y, float)
    if v.size < 2:
        return v, y
    cut = np.flatnonzero(np.abs(np.diff(y)) > jump) + 1
    return np.insert(v, cut, np.nan), np.insert(y, cut, np.nan)


def plot_backbones(surface, ax=None, marks=(), every: int = 1, **kwargs):
    """Fig. 6: A/L against F for every velocity of a surface.

    ``marks`` are ``(V, point index)`` pairs drawn as circles (the points of Fig. 9);
    ``every`` thins the legend (every n-th velocity labelled). Returns the axes.
    """
    fig, ax = _figure(ax)
    for i, (v, br) in enumerate(zip(surface.velocities, surface.branches)):
        if len(br) == 0:
            continue
        f, a = _branch_xy(br, "F", "amplitude")
        n = surface.window_length(br)  # up to where it first leaves the amplitude window
        ax.plot(f[:n], a[:n], label=f"V = {v:g}" if i % every == 0 else None, **kwargs)
    for v, idx in marks:
        br = surface.branch(v)
        f, a = _branch_xy(br, "F", "amplitude")
        ax.plot(f[idx], a[idx], "o", mfc="none", color="k", ms=7)
    ax.set_xlabel("F")
    ax.set_ylabel("A/L")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax


def plot_frequency_levels(surface, frequencies, ax=None, direct=(), **kwargs):
    """Fig. 7: A/L against V at fixed F, the level sets of F on the surface.

    The first crossing of each backbone (from the linear limit) is joined into a line,
    broken where neighbouring speeds differ by more than half the amplitude window
    (separate curves, e.g. on both sides of the critical speed); further crossings
    (backbones that fold back in F) are dots. ``direct`` is a list of branches continued
    in V at fixed frequency, drawn dashed on top.
    """
    fig, ax = _figure(ax)
    window = surface.settings.get("amplitude_range", [0.0, 0.01])[1]
    for f in frequencies:
        lev = surface.frequency_level(f)
        v, a = _broken(*lev.primary(), 0.5 * window)
        (line,) = ax.plot(v, a, "-", marker=".", label=f"F = {f:g}", **kwargs)
        other = lev.order > 0
        ax.plot(lev.velocity[other], lev.result[other], ".", color=line.get_color())
    for br in direct:
        v, a = _branch_xy(br, "lam", "amplitude")
        ax.plot(v, a, "--", color="k", lw=0.8)
    ax.set_xlabel("V")
    ax.set_ylabel("A/L")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_amplitude_levels(surfaces, amplitudes, ax=None, direct=()):
    """Fig. 8: F against V at fixed A/L, for one or more surfaces.

    ``surfaces`` is a list of ``(surface, style)`` with ``style`` a dict of line options
    and a ``"label"`` (e.g. air thick, vacuum thin, as in [KL09]). ``direct``: branches
    continued in V at fixed amplitude, drawn dashed.
    """
    fig, ax = _figure(ax)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for surf, style in surfaces:
        style = dict(style)
        name = style.pop("label", "")
        for k, a in enumerate(amplitudes):
            lev = surf.amplitude_level(a)
            v, f = lev.primary()
            ax.plot(v, f, color=colors[k % len(colors)],
                    label=f"{name} A/L = {a:g}".strip(), **style)
    for br in direct:
        v, f = _branch_xy(br, "lam", "F")
        ax.plot(v, f, "--", color="k", lw=0.8)
    ax.set_xlabel("V")
    ax.set_ylabel("F")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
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
    """Contours of F over (V, A/L) on the primary sheet (each contour is a Fig. 7 curve)."""
    fig, ax = _figure(ax)
    a1 = surface.settings.get("amplitude_range", [0.0, 0.01])[1]
    amps = np.linspace(0.0, a1, n_amplitudes)
    f = surface.sheet(amps)
    cs = ax.contourf(surface.velocities, amps, f.T, levels=levels, cmap="viridis")
    lines = ax.contour(surface.velocities, amps, f.T, levels=cs.levels, colors="k",
                       linewidths=0.5)
    ax.clabel(lines, fontsize=6, fmt="%.2g")
    ax.figure.colorbar(cs, ax=ax, label="F")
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


def plot_deflection_map(deflection, ax=None):
    """w(x, t)/L as an x-t map over one period: inclined stripes are travelling waves."""
    fig, ax = _figure(ax)
    d = deflection
    lim = float(np.max(np.abs(d.w))) or 1.0
    im = ax.pcolormesh(d.x, d.tau / (2 * np.pi), d.w, cmap="RdBu_r", vmin=-lim, vmax=lim,
                       shading="gouraud")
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


# -- level sets joined between neighbouring speeds only (used by contband.paper.surfaces) -----
def plot_level_sets(surface, key: str, values, ax=None, direct=(), label: str = "", **line):
    """Level sets of a surface against V: Fig. 7 (``key="F"``) or Fig. 8 (``key="amplitude"``).

    Fig. 7 draws A/L against V at fixed F, Fig. 8 F against V at fixed A/L. The first
    crossing of each backbone (from the linear limit) is a point of the curve; two points
    are joined only when their speeds are neighbours among the surface's backbones (a
    backbone in between without a crossing leaves a gap) and lie on the same side of the
    critical speed V = 1 (the sub- and supercritical curves are separate). Further
    crossings (backbones that fold back) are dots. ``direct`` holds ``(level, branch)``
    pairs, branches continued in V at that fixed level, drawn dashed in the level's
    colour. ``label`` prefixes the legend entries (e.g. "air"); ``line`` styles the
    level-set lines (e.g. ``lw``). Returns the axes.
    """
    fig, ax = _figure(ax)
    other = "amplitude" if key == "F" else "F"
    speeds = np.array([v for v, b in zip(surface.velocities, surface.branches) if len(b)],
                      float)
    values = list(values)
    lw = float(line.get("lw", 1.5))
    for k, value in enumerate(values):
        color = f"C{k % 10}"
        lev = surface.frequency_level(value) if key == "F" else surface.amplitude_level(value)
        v, y = lev.primary()
        if v.size:
            pos = np.searchsorted(speeds, v)
            cut = np.flatnonzero((np.diff(pos) != 1)
                                 | (np.sign(v[1:] - 1.0) != np.sign(v[:-1] - 1.0))) + 1
            v, y = np.insert(v, cut, np.nan), np.insert(y, cut, np.nan)
        name = "F" if key == "F" else "A/L"
        ax.plot(v, y, "-", marker=".", color=color, label=f"{label} {name} = {value:g}".strip(),
                **line)
        more = lev.order > 0
        ax.plot(lev.velocity[more], lev.result[more], ".", color=color)
    for value, br in direct:
        if len(br) == 0:
            continue
        k = values.index(value) if value in values else len(values)
        v, y = _branch_xy(br, "lam", other)
        ax.plot(v, y, "--", color=f"C{k % 10}", lw=max(0.8, 0.6 * lw))
    ax.set_xlabel("V")
    ax.set_ylabel("A/L" if key == "F" else "F")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax
