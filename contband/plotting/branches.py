"""Plots of branches: curves, special points, legends, and the figure and file helpers.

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


def figure_beside(path, what: str) -> Path:
    """The path of a further figure ``what`` beside ``--plot FILE.EXT``: ``FILE_what.EXT``.

    Every command's ``--plot`` names a file with a figure extension: its first figure
    is that file, and a command that draws more writes them beside it (``fold.png`` and
    ``fold_fold.png`` for a response with its fold curve; ``s.png``, ``s_fig7.png``, ...
    for a surface), in the same format.
    """
    p = Path(path)
    return p.with_name(f"{p.stem}_{what}{p.suffix}")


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


