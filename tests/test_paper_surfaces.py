"""The surfaces section of ``contband reproduce`` (Figs. 6-9), in quick mode (marked slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import contband as cb
from contband.paper import surfaces
from contband.paper.context import Context
from contband.plotting import figure_problems
from contband.systems.linear import PoorlyResolvedModeWarning

#: what the quick 6-element strings near and above V = 1 say
POOR = r"at V = (0\.99|1\.4) is .* off the continuum .*\(n_elements = 6\): refine the mesh"

#: the surfaces section is a long run: `pytest -m slow` (and CI) runs it
pytestmark = pytest.mark.slow

KEYS = ("fig6_air_over_vacuum", "fig7_limit_F", "harmonics_range", "fig8_critical_speed",
        "fig9_phase")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("surfaces")
    lines: list[str] = []
    drawn: list = []
    # the quick 6-element strings near and above V = 1 are poorly resolved, and say so
    with threadpool_limits(1), pytest.warns(PoorlyResolvedModeWarning, match=POOR):
        sec = surfaces.run(Context(mode="quick", out=out, writer=None, log_to=lines.append,
                                   keep=drawn))
    sec.data["drawn"] = drawn
    return sec, out, lines


def _row(sec, model, v, a):
    return next(r for r in sec.data[model]["fig9"] if r["V"] == v and r["A"] == a)


def test_figures_values_tables(quick):
    sec, out, lines = quick
    assert sec.name == "surfaces" and "Figs. 6-9" in sec.title and sec.seconds > 0
    names = [n for n, _ in sec.figures]
    assert {"fig6_backbones.png", "fig7_fixed_frequency.png", "fig8_fixed_amplitude.png",
            "fig9_vacuum.png", "fig9map_vacuum.png", "fig9_air.png", "fig9map_air.png",
            "surface_contours.png"} <= set(names)
    for n, caption in sec.figures:
        assert (out / n).stat().st_size > 10_000 and caption
    for key in KEYS:
        v = sec.values[key]
        assert "string elements" in v.settings and "H = 4" in v.settings and v.note, key
    assert "fluid mesh level 0" in sec.values["fig7_limit_F"].settings
    assert sec.values["harmonics_range"].text == "4–4"
    backbones, comparison, fig9 = sec.tables
    # the band in air at V = 1.4 has no linear fundamental on this mesh: one line why
    assert "| air | 1.4 | 0 |" in backbones and "no branch: no periodic free vibration" in \
        backbones
    assert "rotating-wave backbone" in fig9 and "Fig. 8, A/L = 0.005" in comparison
    assert any("no branch" in ln for ln in lines)
    # the surface backbones are archived by ctx.runner, not again as section branches
    assert sec.branches and not any(":V=" in b.name and "supercritical" not in b.name
                                    and "check" not in b.name for b in sec.branches)
    assert len({b.name for b in sec.branches}) == len(sec.branches)


def test_level_sets_equal_direct_continuation(quick):
    sec, _, _ = quick
    for model in ("vacuum", "air"):
        for key, tol in (("fig7", 1e-11), ("fig8", 1e-9)):
            rows = sec.data[model][key]  # (level, V, surface, direct, diff, H surf., H dir.)
            assert len(rows) >= 2 and np.all(rows[:, 5] == rows[:, 6])
            # same H, same solution: measured 2.6e-14 (Fig. 7) and 1.7e-12 (Fig. 8)
            assert np.abs(rows[:, 4] / rows[:, 2]).max() <= tol
    for br in sec.branches:  # fixed amplitude holds exactly the reported one: 4.4e-16
        if br.settings.get("paper_kind") == "fig8":
            a = br.settings["paper_level"]
            assert len(br) > 10 and np.abs(br.column("amplitude") / a - 1).max() <= 1e-12


def test_fig7_limit_is_the_linear_frequency_at_rest(quick):
    sec, _, _ = quick
    v = sec.values["fig7_limit_F"]
    band = cb.BandInAir(n_elements=6, mesh_level=0)
    omega, _ = band.linear_mode(1)
    assert v.value == pytest.approx(omega / band.frequency_scale(), rel=1e-12)
    # F = 0.29 > F(V = 0) = 0.2744 starts at V = 0 at finite amplitude
    assert "as expected" in v.note and "NOT" not in v.note


def test_fig9_phase_and_amplitudes(quick):
    sec, _, _ = quick
    for model in ("vacuum", "air"):
        for a in (1e-4, 0.01):  # standing wave at rest: measured 1e-17
            assert _row(sec, model, 0.0, a)["span"] <= 1e-12
        for r in sec.data[model]["fig9"]:  # the reported A/L is the mid-span one, exactly
            if "mid" in r:
                assert r["mid"] == pytest.approx(r["A"], rel=1e-9)
                assert r["top"] >= r["mid"] * (1 - 1e-12)
    # V = 0.6, A/L ~ 0: the linear mode's phase span ...
    string = cb.VacuumString(n_elements=6, velocity=0.6)
    _, phi = string.linear_mode(1)
    span = float(np.ptp(np.unwrap(np.angle(phi[string.w_dofs]))))
    r = _row(sec, "vacuum", 0.6, 1e-4)
    # (measured 1.4e-6: the O(A^2) shift, 1e-4 of the change 1.225 -> 1.204 up to A/L = 0.01)
    assert r["span"] == pytest.approx(span, rel=2e-5)
    # ... close to the continuum travelling wave pi V (1 - 2/n_e): FE error 2.5 % on 6 elements
    assert r["span"] == pytest.approx(math.pi * 0.6 * (1 - 2 / 6), rel=0.05)
    # the phase shift grows with the speed, in vacuum and in air
    for model in ("vacuum", "air"):
        s = [_row(sec, model, v, 1e-4)["span"] for v in (0.0, 0.6, 0.99)]
        assert s[0] < s[1] < s[2]
    # the stationary air slows the travelling phase by F_vac/F_air (beta L = pi V F/(1 - V^2)
    # for any stationary added mass): the subcritical shapes do change in air
    vac6, air6 = _row(sec, "vacuum", 0.6, 1e-4), _row(sec, "air", 0.6, 1e-4)
    assert vac6["span"] / air6["span"] == pytest.approx(vac6["F"] / air6["F"], rel=0.1)
    assert "F_vac/F_air" in sec.values["fig9_phase"].note
    # V = 1.4 in air: from the rotating-wave-started backbone, at both amplitudes
    for a in (0.0078, 0.01):
        assert _row(sec, "air", 1.4, a)["source"] == "rotating-wave backbone"


def test_figures_a_reader_trusts(quick):
    """Titles in words, labels, a legend for every line style, no stray points; Fig. 6
    colours its backbones by V with a colour bar; Fig. 9 maps are images."""
    sec, _, _ = quick
    drawn = dict(sec.data["drawn"])
    assert set(drawn) == {n for n, _ in sec.figures}
    for name, fig in drawn.items():
        assert figure_problems(fig) == [], name
    fig6 = drawn["fig6_backbones.png"]
    panels = [a for a in fig6.axes if a.get_label() != "<colorbar>"]
    # quick: five speeds in vacuum, four backbones in air (V = 1.4 has none there)
    for ax, n in zip(panels, (5, 4)):
        colours = {tuple(np.atleast_1d(ln.get_color())) for ln in ax.get_lines()
                   if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 1}
        assert len(colours) == n  # one colour per speed, none repeated
    assert sum(a.get_label() == "<colorbar>" for a in fig6.axes) == 2
    maps = drawn["fig9map_air.png"]
    assert all(not ax.collections for ax in maps.axes if ax.images)
