"""The reproduction sections of ``contband reproduce`` in quick mode (about 16 s in all).

Each section runs into ``tmp_path``; its values must carry their settings and a note,
its figures must exist, and its numbers are checked against references: closed forms,
an independent construction, or a root-finder's own tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from contband.paper import convergence, domain, harmonics, linear, loading, supercritical
from contband.paper.context import Context
from contband.plotting import figure_problems
from contband.systems.linear import PoorlyResolvedModeWarning


@pytest.fixture(scope="module")
def sections(tmp_path_factory):
    """Each section run once in quick mode (by name, on first use)."""
    done = {}

    def get(module):
        name = module.__name__.rsplit(".", 1)[-1]
        if name not in done:
            done[name] = _run(module, tmp_path_factory.mktemp(name))
        return done[name]

    return get


def _run(module, tmp_path):
    lines: list[str] = []
    drawn: list = []
    with threadpool_limits(1):
        sec = module.run(Context(mode="quick", out=tmp_path, log_to=lines.append,
                                 keep=drawn))
    assert lines and sec.seconds > 0 and sec.tables and sec.text
    for key, v in sec.values.items():
        assert "string elements" in v.settings and ";" in v.settings, key
        assert v.note and "\n" not in v.note, key
    for name, caption in sec.figures:
        assert caption and (tmp_path / name).stat().st_size > 10_000, name
    # every figure a reader trusts at a glance: titles in words, labels, legends of every
    # line style, no stray points (contband.plotting.figure_problems)
    assert {n for n, _ in drawn} == {n for n, _ in sec.figures}
    for name, fig in drawn:
        assert figure_problems(fig) == [], name
    return sec


def test_linear_fig2(sections):
    sec = sections(linear)
    v = sec.values
    assert set(v) == {"fig2_F0_air", "F_air_V103_A0", "F_vac_V105_A0", "pramila_ratio"}
    # vacuum FE, 12 elements, V = 1.05: +2.6 % off |1 - V^2| (O(h^2))
    exact = abs(1 - 1.05**2)
    assert 0 < v["F_vac_V105_A0"].value / exact - 1 < 0.03
    assert 0.15 < v["pramila_ratio"].value < 0.30
    c = sec.data["fig2"]
    vv, f_air = np.asarray(c["V"]), np.asarray(c["F_air"])
    sub = vv < 1
    # quasi-static air: the stationary added mass follows the FE curve (measured <= 1.1 %
    # up to V = 0.9; the mode shape changes with V, the formula keeps it)
    rel = np.abs(np.asarray(c["F_stationary_fe"])[sub] / f_air[sub] - 1)
    assert rel[vv[sub] <= 0.9].max() < 0.02
    # V = 1 and 1.4 have no mode (critical speed; lost to FE flutter): NaN and a reason
    assert np.isnan(f_air[vv == 1.0]).all() and np.isnan(f_air[vv == 1.4]).all()
    assert "critical speed" in sec.tables[1] and "flutter" in sec.tables[1]
    assert np.nanmax(f_air) < 0.5  # never a spurious root


def test_a_section_computes_the_same_bits_on_two_workers(sections, tmp_path):
    """Each case of a section runs in a fresh run scope (Context.map): two worker
    processes give the values and tables of one, bit for bit."""
    one = sections(linear)
    with threadpool_limits(1):
        two = linear.run(Context(mode="quick", out=tmp_path, log_to=lambda line: None,
                                 execution={"workers": 2}))
    assert {k: v.value for k, v in two.values.items()} == {
        k: v.value for k, v in one.values.items()}
    assert two.tables == one.tables and two.data["fig2"].keys() == one.data["fig2"].keys()
    for key, curve in one.data["fig2"].items():
        np.testing.assert_array_equal(two.data["fig2"][key], curve)


@pytest.mark.slow
def test_supercritical_V14(sections):
    sec = sections(supercritical)
    vac, air = sec.values["F_vac_V14_A001"], sec.values["F_air_V14_A001"]
    assert "H = 8" in vac.settings and "graded level 1" in air.settings
    # 12 elements: the vacuum HB backbone from the linear limit is the rotating wave
    # (measured 0.49651 against 0.49600: the one-mode construction's error, 1.0e-3)
    assert vac.value == pytest.approx(0.4960, rel=3e-3)
    row = sec.data["air_rows"][0]
    # the first family in air is the rotating-wave estimate (measured 0.17473 / 0.17468)
    assert air.value == pytest.approx(row["estimate"], rel=1e-3)
    # it ends where the tension reaches m v^2: F -> 0
    assert row["top"]["F"] < 0.02
    # the return family passes A/L = 0.01 lower
    assert row["return"]["0.0100"]["F"] < air.value
    assert len(sec.branches) >= 2 and all(len(b) > 5 for b in sec.branches)


@pytest.mark.slow
def test_convergence(sections):
    sec = sections(convergence)
    d = sec.data
    elements = np.array(d["elements"])
    f0 = np.array(d["F_linear"][0.0])
    # at V = 0 the FE fundamental is the closed-form P1 dispersion (measured 4e-14)
    p1 = np.array([convergence.p1_string_frequency(n) for n in elements])
    assert np.max(np.abs(f0 - p1)) < 1e-11
    # O(h^2) in the string elements (measured orders 2.00) at V = 0 and 0.5
    for f, exact in ((f0, 1.0), (np.array(d["F_linear"][0.5]), 0.75)):
        p = np.log(np.abs(f[:-1] / exact - 1) / np.abs(f[1:] / exact - 1)) / math.log(2)
        assert np.all(np.abs(p - 2) < 0.05)
    # the V = 0 backbone at A/L = 0.01 approaches Kirchhoff-Carrier (12 -> 24: order 1.95)
    kc = 1.11741
    e = np.abs(np.array(d["backbone_V0"]) / kc - 1)
    assert e[1] < e[0] / 3
    lv = d["levels"]
    # the default graded level 1 is within 1 % of level 2 (measured 0.79 %); converging:
    # the step 1 -> 2 is smaller than 0 -> 1 (measured 0.22 % < 2.5 %)
    assert abs(lv["graded_L1"] / lv["graded_L2"] - 1) < 0.01
    assert abs(lv["graded_L2"] - lv["graded_L1"]) < abs(lv["graded_L1"] - lv["graded_L0"])
    # the paper layout's level 1 is above the graded level 2 by more than the graded
    # level 1 is (measured 3.8 % against 0.79 %)
    assert lv["paper_L1"] / lv["graded_L2"] - 1 > 3 * abs(lv["graded_L1"] / lv["graded_L2"] - 1)
    assert sec.values["F0_air_default_vs_finest"].text.endswith("%")


def test_domain_paper_f0(sections):
    sec = sections(domain)
    roots = sec.data["roots"]
    assert {"z_extent", "air_density"} <= set(roots)
    for name, r in roots.items():
        # Brent's xtol 1e-7 on the parameter; |dF/dx| < 1 per m (or per kg/m^3) there
        f = domain.f0_domain(name, r["value"], r["level"])
        assert abs(f - domain.TARGET) < 1e-6, name
        assert sec.values[f"domain_{name}_paper"].value == r["value"]
    # the paper's F(0) = 0.221: walls at z = +-0.088 m (measured 0.08823 on level 1)
    assert 0.08 < roots["z_extent"]["value"] < 0.10
    # the added mass is linear in the density, and mode 1 hardly changes its shape: the
    # density root is 1.2 mu(0.221)/mu(1.2) (the stationary formula; measured 1.1e-6)
    f_vac = convergence.p1_string_frequency(12)
    f12 = domain.f0_domain("air_density", 1.2, 1)
    rho = 1.2 * ((f_vac / domain.TARGET) ** 2 - 1) / ((f_vac / f12) ** 2 - 1)
    assert roots["air_density"]["value"] == pytest.approx(rho, rel=1e-4)


@pytest.mark.regression
def test_regression_pin_quoted_linear_values(sections):
    """The linear section's values docs/paper_results.md quotes: this code's values on the
    quick settings (the tests above check them against closed forms and other models)."""
    v = sections(linear).values
    # vacuum FE, 12 elements, V = 1.05 (measured 0.1051697)
    assert v["F_vac_V105_A0"].value == pytest.approx(0.1051697, rel=1e-5)
    # air at V = 0 on the default mesh: 0.2786, within 0.2 % of the converged 0.279
    assert v["fig2_F0_air"].value == pytest.approx(0.279, rel=5e-3)
    # above V = 1 the air raises F over the vacuum value (12 elements: 0.1105 vs 0.0609)
    assert 0.1 < v["F_air_V103_A0"].value < 0.12


@pytest.mark.slow
@pytest.mark.regression
def test_regression_pin_quoted_supercritical_and_convergence_values(sections):
    """The supercritical and convergence values docs/paper_results.md quotes (this code's
    values on the quick settings)."""
    sup = sections(supercritical)
    row = sup.data["air_rows"][0]
    assert sup.values["F_air_V14_A001"].value == pytest.approx(0.1747, rel=1e-3)
    # the family ends at A/L = 0.0167 (measured) and returns at A/L = 0.01 with F = 0.1263
    assert 0.0165 < row["top"]["amplitude"] < 0.0172
    assert row["return"]["0.0100"]["F"] == pytest.approx(0.1263, rel=1e-2)
    # the paper layout's level 1 is 3.8 % above the converged 0.279 (measured)
    assert sections(convergence).data["levels"]["paper_L1"] / 0.279 - 1 > 0.03


def test_loading(sections):
    sec = sections(loading)
    rho = sec.values["loading_density"].value
    # the density that gives the paper's F(0) = 0.221: 1.6 times air (measured 1.958)
    assert 1.85 < rho < 2.05
    for q in ("fig7_limit_F", "fig2_F0_air", "F_air_V103_A0", "F_air_V14_A001"):
        assert f"calibrated:{q}" in sec.values, q
    base = loading.Loaded(loading.Mesh(12))
    roots = sec.data["roots"][loading.Mesh(12).text]
    # Brent's root reproduces the quote to its tolerance (rtol 1e-5 on rho: |dF| < 1e-5)
    for t in loading.TARGETS:
        assert abs(base.value(t.key, roots[t.key]) - t.paper) < 1e-5, t.key
    # the added mass is linear in the density and mode 1 keeps its shape: the F0 root is
    # 1.2 mu(0.221) / mu(1.2) (the stationary formula; measured to 3e-5)
    f_vac = convergence.p1_string_frequency(12)
    f12 = base.value("F0", 1.2)
    mu = ((f_vac / 0.221) ** 2 - 1) / ((f_vac / f12) ** 2 - 1)
    assert roots["F0"] == pytest.approx(1.2 * mu, rel=1e-3)
    # the air is quasi-static: the compressible coupled mode agrees to 2e-4 (measured)
    table = next(t for t in sec.tables if t.startswith("Compressibility"))
    diffs = [float(ln.split("|")[-2]) for ln in table.splitlines()[4:]]
    assert diffs and max(abs(d) for d in diffs) < 1e-3
    assert "Verdict" in sec.data["summary"]


def test_harmonics_readings(sections):
    # the quick case near V = 1 on 6 elements is poorly resolved, and says so (the report
    # lists it among the library warnings)
    with pytest.warns(PoorlyResolvedModeWarning, match=r"V = 0\.99 .*n_elements = 6"):
        sec = sections(harmonics)
    res = {r["case"]: r for r in sec.data["results"]}
    r = res["vacuum, V = 0"]
    rows = r["rows"]
    # every reading is below 0.1 from H = 4 on this standing wave; our estimate of the
    # harmonics beyond H is the true ratio (measured 6.9e-5 against 7.0e-5 at 12 el.)
    assert all(v == 4 for k, v in r["needed"].items() if k != "frequency error")
    assert rows[4]["ours"] == pytest.approx(rows[4]["true beyond"], rel=0.3)
    # the frequency converges spectrally in H
    err = [rows[h]["frequency error"] for h in (4, 6, 8)]
    assert err[0] > 10 * err[1] > 100 * err[2]


def test_air_loading_study_writes_and_plots(tmp_path, monkeypatch):
    import importlib.util
    import json
    import pathlib

    monkeypatch.setitem(loading.PLANS, "quick", loading.Plan(
        string_meshes=(12,), fluid_meshes=(), walls=(1.0, 0.1), wall_meshes=(12,),
        hb_harmonics=()))
    here = pathlib.Path(__file__).resolve().parents[1] / "studies" / "air_loading"
    mods = []
    for name in ("run", "plot"):
        spec = importlib.util.spec_from_file_location(f"air_loading_{name}", here / f"{name}.py")
        mods.append(importlib.util.module_from_spec(spec))
        spec.loader.exec_module(mods[-1])
    res = mods[0].main("quick", tmp_path)
    saved = json.loads((tmp_path / "loading_quick.json").read_text())
    assert saved["calibrated"] == pytest.approx(res["calibrated"])
    assert "Verdict" in (tmp_path / "loading_quick.md").read_text()
    png = mods[1].main("quick", tmp_path)
    assert png.stat().st_size > 10_000


def test_surfaces_name_the_backbones_that_missed_their_tolerance():
    """The default run's surfaces (tol-checked) name each backbone with a flagged point by
    its speed: the surface's backbones carry no window of their own (this was a KeyError
    'paper_window' that failed the whole section)."""
    from types import SimpleNamespace as NS

    from contband.paper import surfaces

    class _Branch(list):  # len() and .points, .settings as a Branch
        def __init__(self, pts, settings):
            super().__init__(pts)
            self.points, self.settings = pts, settings

    def branch(flags, **settings):  # None: a point without the flag (H fixed)
        return _Branch([NS(data={} if f is None else {"tolerance_met": f}) for f in flags],
                       settings)

    good = NS(velocities=np.array([0.0, 0.6, 0.99]),
              branches=[branch([True, True]), branch([True, False, True]), branch([None])])
    checks = [branch([True, False], paper_window=[0.99, 0.99]), branch([True],
                                                                       paper_window=[0.0, 0.0])]
    r = NS(good=good, plan=NS(label="air"), kind=lambda k: checks if k == "check" else [])
    assert surfaces.tolerance_missed({"air": r}) == ["air V = 0.6", "air V = 0.99"]


@pytest.mark.slow
def test_harmonics_case_at_the_internal_resonance_of_a_fine_string():
    """48 elements, V = 0.5, H = 8: the backbone ends at the 1:3 internal resonance's fold
    (A/L = 0.00778, docs/stability.md) with no branch point before it; the case's point is
    the last one below 0.97 of the fold's amplitude (it was 'not reached' with BPs only)."""
    case = harmonics.Case("t", "fine mesh at the 1:3 internal resonance", "bp", "vacuum", 0.5,
                          n_elements=48)
    br, p = harmonics.point_of(case)
    lp = [q.data["amplitude"] for _, q in br.special("LP")]
    assert lp and lp[0] == pytest.approx(0.007779, rel=1e-3)  # docs/stability.md
    assert 0.9 * lp[0] < p.data["amplitude"] <= 0.97 * lp[0]  # measured 0.0072686


def test_surfaces_leave_out_a_backbone_that_wanders_or_misses_its_tolerance():
    """The default run's air backbone at V = 1.05 used its 150 points through branch points
    (F from 0.435 down to 0.02 and back, 75 points above ε2 = 0.1 at 32 harmonics); now it
    ends after 96 points in a cluster of resonances with modes of the mesh: not the
    fundamental's backbone either way, so not drawn; a clean one and a slightly flagged one
    stay."""
    from types import SimpleNamespace as NS

    from contband._core.status import Status
    from contband.paper import surfaces

    class _Branch(list):
        def __init__(self, f, flags, status=Status.REACHED_END):
            a = np.linspace(0.0, 0.01, len(f))
            super().__init__(NS(label="", data={"tolerance_met": ok, "F": x, "amplitude": y})
                             for ok, x, y in zip(flags, f, a))
            self.points, self.status = list(self), status
            self.cols = {"F": np.asarray(f, float), "amplitude": a}

        def column(self, key):
            return self.cols[key]

    n = 40
    clean = _Branch(np.linspace(0.28, 0.31, n), [True] * n)
    slightly = _Branch(np.linspace(0.2, 0.25, n), [True] * 35 + [False] * 5)
    wanders = _Branch(np.r_[np.linspace(0.435, 0.02, n // 2), np.linspace(0.02, 0.1, n // 2)],
                      [True] * n, Status.MAX_POINTS)
    unresolved = _Branch(np.linspace(0.1, 0.12, n), [True] * 20 + [False] * 20)
    # what the same backbone at V = 1.05 in air does now: it ends in a cluster of
    # resonances with modes of the mesh (96 points, 21 of them above the tolerance)
    cluster = _Branch(np.r_[np.linspace(0.435, 0.02, n // 2), np.linspace(0.02, 0.1, n // 2)],
                      [True] * 31 + [False] * 9, Status.INTERNAL_RESONANCE)
    cluster.settings = {"end_rule": "cluster"}
    surf = NS(velocities=np.array([0.0, 0.6, 1.05, 1.03, 1.06]),
              branches=[clean, slightly, wanders, unresolved, cluster], window_length=len)
    out = surfaces.suspects(surf)
    assert set(out) == {1.05, 1.03, 1.06}
    assert "without ending" in out[1.05] and "not converged in H" in out[1.03]
    assert "a cluster of branch points of resonances with modes of the mesh" in out[1.06]
