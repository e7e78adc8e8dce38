"""Plots of branches; the only module of the package that imports matplotlib."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

MARKERS = {"LP": ("o", "tab:red"), "BP": ("s", "tab:green"), "EP": ("x", "k"),
           "PD": ("D", "tab:purple"), "NS": ("^", "tab:orange")}


def _col(branch, key):
    if hasattr(branch, "columns"):
        return np.asarray(branch.columns[key]), list(branch.labels)
    return branch.column(key), [p.label for p in branch.points]


def plot_branch(branch, x: str = "F", y: str = "amplitude", ax=None, label: str | None = None,
                **kwargs):
    """Draw ``y`` against ``x`` for a :class:`Branch` or a loaded ``BranchTable``.

    Labelled points (LP, BP, ...) are marked. Where the branch has a ``stable``
    column, unstable parts are dashed.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4.5))
    xs, labels = _col(branch, x)
    ys, _ = _col(branch, y)
    try:
        stable, _ = _col(branch, "stable")
    except KeyError:
        stable = None
    name = label if label is not None else getattr(branch, "name", None)
    if stable is None or np.all(np.isnan(stable)):
        (line,) = ax.plot(xs, ys, label=name, **kwargs)
    else:
        st = stable > 0.5
        (line,) = ax.plot(np.where(st, xs, np.nan), np.where(st, ys, np.nan), label=name,
                          **kwargs)
        ax.plot(np.where(~st, xs, np.nan), np.where(~st, ys, np.nan), "--",
                color=line.get_color())
    for i, lb in enumerate(labels):
        if lb in MARKERS and lb != "EP":
            m, c = MARKERS[lb]
            ax.plot(xs[i], ys[i], m, color=c, ms=6, mfc="none")
            ax.annotate(lb, (xs[i], ys[i]), textcoords="offset points", xytext=(4, 4),
                        fontsize=8, color=c)
    ax.set_xlabel({"F": "F (non-dimensional frequency)", "frequency": "omega"}.get(x, x))
    ax.set_ylabel({"amplitude": "A (non-dimensional)"}.get(y, y))
    ax.grid(True, alpha=0.3)
    return ax


def save_plot(branches, path, x: str = "F", y: str = "amplitude", title: str | None = None):
    """Plot one or more branches and write a PNG (no GUI backend is needed)."""
    fig = Figure(figsize=(6, 4.5))
    ax = fig.subplots()
    for b in branches if isinstance(branches, (list, tuple)) else [branches]:
        plot_branch(b, x, y, ax=ax)
    if title:
        ax.set_title(title)
    if len(ax.get_lines()) > 1:
        ax.legend(fontsize=8)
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
