"""Plots of branches; the only module of the package that imports matplotlib."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from contband._core.errors import ParameterError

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
    except (KeyError, ParameterError):  # a table lacks it / a branch without stability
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
    """Plot one or more branches and write a PNG."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for b in branches if isinstance(branches, (list, tuple)) else [branches]:
        plot_branch(b, x, y, ax=ax)
    if title:
        ax.set_title(title)
    if len(ax.get_lines()) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
