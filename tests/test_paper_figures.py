"""The figure checker of the reproduction, and the drawing helpers it relies on.

Every section test (``tests/test_paper_sections.py``, ``test_paper_surfaces.py``,
``test_reproduce.py``) runs :func:`contband.plotting.figure_problems` on each figure it
draws; here the checker itself is shown to catch what it is for (a raw key as a title, a
line style without a legend entry, an isolated point, a curve of NaN), and the x-t map and
level sets are checked against their data.
"""

from __future__ import annotations

import numpy as np
import pytest

from contband import plotting
from contband.plotting import figure_problems, new_axes


def _ax(title="Backbones at fixed speed"):
    ax = new_axes()
    ax.set_title(title)
    ax.set_xlabel("F")
    ax.set_ylabel("A/L")
    return ax


def test_a_clean_figure_has_no_problems():
    ax = _ax()
    ax.plot([0, 1, 2], [0, 1, 4], "-", label="level set")
    t = np.linspace(0, 1, 200)  # a fold over many short steps is no zigzag
    ax.plot(1 + t * (1 - t), t, "-", label="a backbone with a fold")
    ax.plot([0, 1, 2], [1, 2, 3], "--", label="direct")
    ax.legend()
    assert figure_problems(ax.figure) == []


@pytest.mark.parametrize("bad, expected", [
    ("title", "reads like a key"),
    ("legend", "line styles without a legend entry"),
    ("no legend", "no legend"),
    ("isolated", "isolated point"),
    ("nan", "without finite points"),
    ("labels", "axis label is missing"),
    ("zigzag", "turns back on itself"),
])
def test_the_checker_catches(bad, expected):
    ax = _ax("Fig4: radiation_all" if bad == "title" else "Backbones at fixed speed")
    if bad == "labels":
        ax.set_ylabel("")
    ax.plot([0, 1, 2], [0, 1, 4], "-", label="level set")
    if bad in ("legend", "no legend"):
        ax.plot([0, 1, 2], [1, 2, 3], "--")
    if bad == "isolated":
        ax.plot([0, 1, 2, 3, 4], [0, np.nan, 2, np.nan, 4], "-")
    if bad == "nan":
        ax.plot([np.nan, np.nan], [1, 2], "-")
    if bad == "zigzag":  # crossings joined in the wrong order: out to F = 0.22 and back
        ax.plot([0.0, 0.6, 0.75, 0.82, 0.87, 1.0], [0.4, 1.3, -0.3, -14.5, -0.1, 0.1], "-")
    if bad != "no legend":
        ax.legend()
    problems = figure_problems(ax.figure)
    assert any(expected in p for p in problems), problems


class _Deflection:
    """A travelling wave sampled like contband.analyses.shapes.Deflection."""

    def __init__(self, n_x=13, n_t=16):
        self.x = np.linspace(0, 1, n_x)
        self.tau = 2 * np.pi * np.arange(n_t) / n_t
        self.w = np.sin(np.pi * self.x)[None, :] * np.cos(self.tau[:, None]
                                                         - 2.0 * self.x[None, :])


def test_deflection_grid_interpolates_the_samples():
    d = _Deflection()
    x, t, w = plotting.deflection_grid(d, nx=121, nt=161)
    assert np.isfinite(w).all() and w.shape == (161, 121)
    # at the nodes and sample times the image is the data (linear interpolation)
    i = np.searchsorted(x, d.x[4])
    j = np.searchsorted(t, d.tau[4] / (2 * np.pi))
    assert x[i] == pytest.approx(d.x[4]) and t[j] == pytest.approx(d.tau[4] / (2 * np.pi))
    assert w[j, i] == pytest.approx(d.w[4, 4], abs=1e-12)
    # periodic: the last row (t = T) repeats the first (t = 0)
    np.testing.assert_allclose(w[-1], w[0], atol=1e-15)
    ax = _ax("x-t map")
    plotting.plot_deflection_map(d, ax)
    assert ax.images and not ax.collections  # an image, not Gouraud triangles (bands)


def test_value_colors_span_the_values():
    colors, sm = plotting.value_colors([0.0, 0.5, 1.4])
    assert len({tuple(c) for c in colors}) == 3
    assert sm.norm.vmin == 0.0 and sm.norm.vmax == 1.4


def test_fig4_pairs_crossings_on_the_same_part_of_the_curve():
    """Fig. 4 compares two curves AB at equal amplitude: a level that the more damped curve
    crosses on its rising part and the other does not (it starts above it) pairs only the
    two falling crossings (pairing the k-th crossings compared F = 0.50 with 1.33)."""
    import contband as cb
    from contband.paper import formulations as fm

    def curve(c, levels=()):
        return cb.forced_response(cb.Duffing(c=c, k3=1.0, force=0.1), (0.5, 2.5),
                                  harmonics=5, report_amplitude=levels)

    a0, b0 = (curve(c).points[0].data["amplitude"] for c in (0.1, 0.2))
    assert b0 < a0  # measured 0.13042 < 0.13125
    levels = np.array([0.5 * (a0 + b0), 0.2, 0.3])
    a, b = curve(0.1, levels), curve(0.2, levels)
    ca, cb_ = fm.crossings(a, levels), fm.crossings(b, levels)
    assert (0, 0, 0) in cb_ and (0, 0, 0) not in ca and (0, 2, 0) in ca
    for key in set(ca) & set(cb_):  # the same level on the same part: F within 3 %
        assert abs(cb_[key][1] / ca[key][1] - 1) < 0.03, key  # measured <= 2.6 %
    d = fm.radiation_at_equal_amplitude(a, b, levels)
    assert d["rising"].size == 2 and d["falling"].size == 3
    assert np.abs(np.concatenate(list(d.values()))).max() < 3.0


def test_the_checker_catches_a_colour_nothing_names():
    ax = _ax()
    ax.plot([0, 1, 2], [0, 1, 4], "-", color="C0", label="F = 0.23")
    ax.plot([0, 1, 2], [1, 2, 3], "-", color="C1")  # same style, another colour, no name
    ax.legend()
    assert any("colours without a legend entry" in p for p in figure_problems(ax.figure))
    from matplotlib.patches import Patch

    ax.legend(handles=[*ax.get_legend_handles_labels()[0], Patch(color="C1", label="F = 0.3")])
    assert figure_problems(ax.figure) == []
    ax2 = _ax()
    _, sm = plotting.value_colors([0.0, 1.0])
    ax2.plot([0, 1], [0, 1], color="C0")
    ax2.plot([0, 1], [1, 2], color="C1")
    plotting.colorbar(ax2, sm, "V")  # a colour bar names the colours
    assert figure_problems(ax2.figure) == []


class _Surface:
    """A surface like contband.analyses.surface.Surface: F = |1 - V^2| (1 + 30 A/L)."""

    settings = {"amplitude_range": [0.0, 0.01]}
    velocities = [0.0, 0.5, 0.9, 1.2, 1.4]

    def sheet(self, amps):
        v = np.asarray(self.velocities)[:, None]
        return np.abs(1 - v**2) * (1 + 30 * np.asarray(amps)[None, :])


def test_surface_contours_are_not_interpolated_across_the_critical_speed():
    ax = _ax("The surface: contours of F")
    plotting.plot_surface_contour(_Surface(), ax=ax)
    xs = np.concatenate([p.vertices[:, 0] for c in ax.collections for p in c.get_paths()
                         if len(p.vertices)])
    assert xs.min() == 0.0 and xs.max() == 1.4
    assert not np.any((xs > 0.9 + 1e-12) & (xs < 1.2 - 1e-12))  # a gap over V = 1
    assert sum(a.get_label() == "<colorbar>" for a in ax.figure.axes) == 1
