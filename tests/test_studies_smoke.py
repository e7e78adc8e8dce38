"""Smoke runs of the studies and the Table 1 benchmark (coarse mesh, short range; marked slow)."""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from contband.systems.linear import PoorlyResolvedModeWarning

#: the quick 6-element strings near and above V = 1 are poorly resolved, and say so
POOR = r"at V = (0\.99|1\.4) is .* off the continuum .*\(n_elements = 6\): refine the mesh"

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: study smoke runs are long checks: `pytest -m slow` (and CI) runs them
pytestmark = pytest.mark.slow


def _load(rel):
    spec = importlib.util.spec_from_file_location(rel.replace("/", "_")[:-3], ROOT / rel)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fig45_smoke_decomposed_equals_full_and_truncation(tmp_path):
    run = _load("studies/formulation_errors_fig45/run.py")
    with threadpool_limits(1):
        _, err = run.run(0, (0.22, 0.224), modes=(10, 200), fig4=run.FIG4[:1],
                         radiations=("none",), out=tmp_path / "f.h5")
    e = err["none"]
    assert len(e["amplitude"]) >= 8 and np.all(np.isfinite(e["decomposed"]))
    # percent, at the same amplitudes: measured 3.5e-13
    assert np.max(np.abs(e["decomposed"])) <= 3.5e-11
    # with the static correction the truncation error decreases with the mode count
    assert np.max(np.abs(e["modal_200_scyes"])) < np.max(np.abs(e["modal_10_scyes"]))
    assert (tmp_path / "f.h5").exists()


def test_fig3_and_bench_smoke(tmp_path):
    fig3 = _load("studies/response_band_fig3/run.py")
    bench = _load("studies/benchmarks/bench_table1.py")
    with threadpool_limits(1):
        br = fig3.run(0, "decomposed", "none", (0.22, 0.224), tmp_path / "fig3.h5")
        assert br.success and len(br) >= 3
        rows = bench.table1(0, 1, 1, (0.22, 0.223), formulations=("decomposed", "modal"))
    assert {r["formulation"] for r in rows} == {"decomposed", "modal"}
    assert all(r["success"] and r["solve"] > 0 for r in rows)


def test_fold_curve_duffing_smoke(tmp_path):
    run = _load("studies/fold_curve_duffing/run.py")
    curve, responses, rows = run.main(**run.SMOKE, out=tmp_path)
    assert curve.success and len(curve.special("CP")) == 1
    # folds of the check responses on the curve: measured <= 1.0e-15
    assert rows and all(r[3] <= 1e-13 for r in rows)
    assert (tmp_path / "fold_curve.h5").exists() and (tmp_path / "fold_curve.png").exists()


def test_surface_vacuum_study_smoke(tmp_path):
    run = _load("studies/surface_string_vacuum/run.py")
    plot = _load("studies/surface_string_vacuum/plot.py")
    with threadpool_limits(1), pytest.warns(PoorlyResolvedModeWarning, match=POOR):
        res = run.main(**run.QUICK, out=tmp_path, verbose=False)
    assert not res["refusals"] and not res["notes"]
    # Figs. 7 and 8: direct continuation = level set (same discretization): measured 2e-12
    for key in ("fig7", "fig8"):
        rows = res[key]  # (level, V, surface, direct, diff, H surface, H direct)
        assert len(rows) >= 2 and np.all(rows[:, 5] == rows[:, 6])
        assert np.abs(rows[:, 4] / rows[:, 2]).max() <= 1e-10
    assert all("F" in r for r in res["fig9"])  # every Fig. 9 point has a branch
    written = plot.main(out=tmp_path)
    assert len(written) == 6 and all(p.exists() for p in written)


def test_surface_air_study_smoke(tmp_path):
    run = _load("studies/surface_band_air/run.py")
    with threadpool_limits(1), pytest.warns(PoorlyResolvedModeWarning, match=POOR):
        res = run.main(**run.QUICK, out=tmp_path, verbose=False)
    rows = np.concatenate([res["fig7"], res["fig8"]])
    assert len(rows) >= 4 and np.abs(rows[:, 4] / rows[:, 2]).max() <= 1e-10  # measured 2e-14
    assert res["reference"] is not None and (tmp_path / "surface_air.h5").exists()
    # whatever V = 1.4 gives (a branch or a recorded refusal), the other points exist
    assert all("F" in r for r in res["fig9"] if r["V"] < 1)


def test_band_stability_study_smoke():
    run = _load("studies/band_stability/run.py")
    res = run.main(quick=True)
    by_rad = {b["radiation"]: b for b in res["mode_convergence"]}
    # the numbers of docs/stability.md's table (5 and 20 modes): closed box decay rates to
    # 1.3e-4 and 1.2e-4, radiation 0.26 and 0.24
    closed, rad = by_rad["none"]["modes"], by_rad["all"]["modes"]
    assert f"{closed[5]['max_dlambda']:.2f} {closed[20]['max_dlambda']:.2f}" == "0.14 0.13"
    assert f"{closed[5]['max_dRe']:.1e} {closed[20]['max_dRe']:.1e}" == "1.3e-04 1.2e-04"
    assert f"{rad[5]['max_dRe']:.2f} {rad[20]['max_dRe']:.2f}" == "0.26 0.24"
    assert 0.02 < min(by_rad["none"]["exact_decay_rates"]) < max(
        by_rad["none"]["exact_decay_rates"]) < 0.032
    assert res["companion"]["qz_s"] > res["companion"]["standard_s"]


def test_harmonic_accuracy_calibration_smoke():
    run = _load("studies/harmonic_accuracy/run.py")
    with threadpool_limits(1):
        lines = run.main(quick=True)
    rows = [ln for ln in lines if ln.startswith("Duffing backbone")]
    assert len(rows) == 2
    for ln in rows:  # the estimate tracks the true error (measured 1.00 .. 1.03)
        lo, hi = (float(v) for v in ln.split()[-3:][::2])
        assert 0.9 <= lo <= hi <= 1.1
# -- studies of issue 8 (physics and convergence); each < ~6 s -------------------------------
def test_linear_band_fig2_smoke(tmp_path):
    run = _load("studies/linear_band_fig2/run.py")
    with threadpool_limits(1):
        res = run.main(**run.SMOKE, out=tmp_path)
    f_air = np.array(res["F_air"], dtype=float)
    # V = 1 and 1.2 have no mode 1 (critical speed; lost to FE flutter): NaN with a reason
    assert np.isnan(f_air[2]) and np.isnan(f_air[4]) and {"1", "1.2"} <= set(
        res["reasons"]["air"])
    assert np.all(f_air[~np.isnan(f_air)] < 0.3)  # never a spurious root
    assert (tmp_path / "fig2.json").exists()


def test_linear_band_mesh_smoke(tmp_path):
    run = _load("studies/linear_band_mesh/run.py")
    with threadpool_limits(1):
        res = run.main(**run.SMOKE, out=tmp_path)
    f = {(r["fluid_mesh"], r["slit_edges"], r["level"]): r["F0"] for r in res["levels"]}
    # the graded default is within 1 % of the converged 0.2788 (full study), the paper
    # layout's level 1 is 4 % high (measured 0.27871 and 0.28957)
    assert abs(f["graded", "doubled", 1] / 0.2788 - 1) < 0.01
    assert f["paper", "doubled", 1] / 0.2788 - 1 > 0.03
    assert (tmp_path / "mesh.json").exists()


def test_backbone_string_supercritical_smoke(tmp_path):
    run = _load("studies/backbone_string_supercritical/run.py")
    with threadpool_limits(1):
        res = run.main(**run.SMOKE, out=tmp_path)
    fe, rw = res["fe"][0], res["rotating_wave"][0]
    # 12 elements: the HB backbone from the linear limit is the rotating wave (0.4965/0.4960)
    assert fe["F"]["0.0100"] == pytest.approx(rw["0.0100"], rel=3e-3)


def test_backbone_band_supercritical_smoke(tmp_path):
    run = _load("studies/backbone_band_supercritical/run.py")
    with threadpool_limits(1):
        res = run.main(**run.SMOKE, out=tmp_path)
    hb, rw = res["hb"][0], res["rotating_wave"][0]
    # the HB solution started from the rotating-wave estimate at A/L = 0.01 is that estimate
    # (12 elements, graded level 1, H = 6: both 0.1747, measured difference < 1e-4)
    assert hb["first"]["0.0100"]["F"] == pytest.approx(rw["F_0.0100"], rel=1e-3)
    assert rw["amplitude_max"] > 0.0165  # the branch ends where T -> m v^2 (F -> 0)
