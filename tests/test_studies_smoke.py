"""Smoke tests of the Table 1 benchmark and the Fig. 3/4/5 studies (coarse mesh, short range)."""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _load(rel):
    spec = importlib.util.spec_from_file_location(rel.replace("/", "_")[:-3], ROOT / rel)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_fig45_smoke_decomposed_equals_full_and_truncation(tmp_path):
    run = _load("studies/formulation_errors_fig45/run.py")
    with threadpool_limits(1):
        _, err = run.run(0, (0.22, 0.224), modes=(10, 200), fig4=run.FIG4[:1],
                         radiations=("none",), out=tmp_path / "f.h5")
    e = err["none"]
    assert len(e["amplitude"]) >= 8 and np.all(np.isfinite(e["decomposed"]))
    assert np.max(np.abs(e["decomposed"])) <= 1e-8  # percent, at the same amplitudes
    # with the static correction the truncation error decreases with the mode count
    assert np.max(np.abs(e["modal_200_scyes"])) < np.max(np.abs(e["modal_10_scyes"]))
    assert (tmp_path / "f.h5").exists()


@pytest.mark.slow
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
    assert rows and all(r[3] <= 1e-7 for r in rows)  # folds of the check responses on the curve
    assert (tmp_path / "fold_curve.h5").exists() and (tmp_path / "fold_curve.png").exists()


def test_harmonic_accuracy_calibration_smoke():
    run = _load("studies/harmonic_accuracy/run.py")
    with threadpool_limits(1):
        lines = run.main(quick=True)
    rows = [ln for ln in lines if ln.startswith("Duffing backbone")]
    assert len(rows) == 2
    for ln in rows:  # the estimate tracks the true error (measured 1.00 .. 1.03)
        lo, hi = (float(v) for v in ln.split()[-3:][::2])
        assert 0.9 <= lo <= hi <= 1.1
