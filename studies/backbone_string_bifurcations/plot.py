"""Plot output/bifurcations.h5 (run.py): backbones with branch points, and their convergence.

``backbones.png``: F against A/L of the main backbone at each V (solid; LP and BP
marked, the BPs annotated with the modes of the crossing branch) with the secondary
branches switched at its BPs (dashed), and the symmetry-breaking (even-harmonic) share
of the transverse energy along them. ``convergence.png``: the V = 0.5 backbones for each
mesh at its largest H; the fold amplitude, the frequency shift at the fold and the FE
detuning against the element size; the fold amplitude against H.
"""

from __future__ import annotations

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import contband as cb  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parent / "output"
MARK = {"LP": ("s", "tab:red"), "BP": ("o", "tab:green")}


def _points(table):
    return table.settings.get("special_points", [])


def _short(content) -> str:
    return "+".join(f"k{k}{name}" for k, name, _ in content[:2])


def _draw(ax, table, style="-", color=None, label=None, annotate=False, lw=1.2):
    a, f = table["amplitude"], table["F"]
    kw = {} if color is None else {"color": color}
    (line,) = ax.plot(a, f, style, lw=lw, label=label, **kw)
    for s in _points(table):
        m, c = MARK[s["label"]]
        ax.plot(s["A"], s["F"], m, mfc="none", color=c, ms=6)
        if annotate and s["label"] == "BP":
            ax.annotate(_short(s["crossing"]), (s["A"], s["F"]), textcoords="offset points",
                        xytext=(5, -9), fontsize=7, color=c)
    return line


def backbones(tables, path):
    """F vs A/L with secondary branches, and the symmetry-breaking share along them."""
    mains = [t for t in tables.values() if t.settings.get("study_role") == "main"]
    mains.sort(key=lambda t: t.settings["study_velocity"])
    fig, axes = plt.subplots(2, len(mains), figsize=(6.5 * len(mains), 8.5), squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1]})
    for col, main in enumerate(mains):
        st = main.settings
        ax, ax2 = axes[0, col], axes[1, col]
        _draw(ax, main, "k-", label="mode-1 backbone", annotate=True)
        ax2.plot(main["F"], main["asymmetry"], "k-", lw=1.2, label="backbone")
        secs = [t for t in tables.values() if t.settings.get("study_parent") == main.name]
        for j, sec in enumerate(secs):
            color = f"C{j}"
            name = sec.name.rsplit("_", 1)[-1]
            _draw(ax, sec, "--", color=color, label=f"secondary from {name}", lw=1.0)
            ax2.plot(sec["F"], sec["asymmetry"], "--", color=color, lw=1.0, label=name)
        ax.set_xlabel("A/L (mid-span)")
        ax.set_ylabel("F = omega / omega_l0")
        ax.set_title(f"V = {st['study_velocity']}, {st['study_n_elements']} elements, "
                     f"H = {st['study_harmonics']}  (square: LP, circle: BP)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax2.set_xlabel("F")
        ax2.set_ylabel("even-harmonic share of w energy")
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _fold(table):
    return next((s for s in _points(table) if s["label"] == "LP"), None)


def convergence(tables, path, velocity=0.5):
    """Fold location against mesh and H at one velocity (the grid of run.py)."""
    grid = [t for t in tables.values() if t.settings.get("study_role") in ("grid", "main")
            and t.settings.get("study_velocity") == velocity]
    if not grid:
        return None
    by_mesh: dict[int, list] = {}
    for t in grid:
        by_mesh.setdefault(t.settings["study_n_elements"], []).append(t)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(17, 5))
    hs, a_lp, df_lp, d3, d2 = [], [], [], [], []
    for j, ne in enumerate(sorted(by_mesh)):
        ts = sorted(by_mesh[ne], key=lambda t: t.settings["study_harmonics"])
        best = ts[-1]
        _draw(a1, best, "-", color=f"C{j}", lw=1.0,
              label=f"{ne} el., H = {best.settings['study_harmonics']}")
        det = best.settings["fe_detuning"]
        hs.append(1.0 / ne)
        d2.append(det["2"])
        d3.append(det["3"])
        lp = _fold(best)
        a_lp.append(lp["A"] if lp else np.nan)
        df_lp.append(lp["F"] - best["F"][0] if lp else np.nan)
        hh = [t.settings["study_harmonics"] for t in ts]
        aa = [(_fold(t) or {"A": np.nan})["A"] for t in ts]
        a3.plot(hh, aa, "o-", color=f"C{j}", label=f"{ne} el.")
    a1.set_xlim(0, min(0.02, a1.get_xlim()[1]))
    a1.set_ylim(0.74, 1.05)
    a1.set_xlabel("A/L")
    a1.set_ylabel("F")
    a1.set_title(f"V = {velocity}: backbone per mesh (largest H)", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    h = np.array(hs)
    for y, lab, m in ((a_lp, "A/L at the fold (LP)", "s-"),
                      (df_lp, "F_LP - F0", "o-"),
                      (d3, "delta3 = omega3/(3 omega1) - 1", "^--"),
                      (d2, "delta2 = omega2/(2 omega1) - 1", "v--")):
        a2.loglog(h, y, m, label=lab)
    ref = h / h[-1]  # reference slopes through the finest mesh
    a2.loglog(h, d3[-1] * ref ** 2, "k:", lw=0.8, label="slope 2")
    a2.loglog(h, a_lp[-1] * ref, "k-.", lw=0.8, label="slope 1")
    a2.set_xlabel("h / L = 1 / n_elements")
    a2.set_title("fold location and FE detuning vs element size", fontsize=9)
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3, which="both")
    a3.set_xlabel("harmonics H")
    a3.set_ylabel("A/L at the fold (LP)")
    a3.set_title("harmonic convergence of the fold (no point: no fold in range)", fontsize=9)
    a3.legend(fontsize=7)
    a3.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot(archive=OUT / "bifurcations.h5", out=OUT):
    """Write ``backbones.png`` and ``convergence.png`` next to ``archive``."""
    out = pathlib.Path(out)
    tables = cb.load(archive)
    paths = [backbones(tables, out / "backbones.png"), convergence(tables, out / "convergence.png")]
    for p in paths:
        if p is not None:
            print(f"wrote {p}")
    return [p for p in paths if p is not None]


if __name__ == "__main__":
    plot(*(pathlib.Path(a) for a in sys.argv[1:3]))
