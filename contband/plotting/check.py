"""Checks of a drawn figure, as a reader would make them.

The tests run :func:`figure_problems` on every figure of the reproduction.
"""

from __future__ import annotations

import numpy as np

from contband.plotting.surfaces import _runs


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
