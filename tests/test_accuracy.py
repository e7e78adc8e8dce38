"""The accuracy contract of harmonics="auto", its flags, [KL09]'s criterion, and the
per-analysis defaults (StepOptions partial overrides)."""

import dataclasses

import numpy as np
import pytest

import contband as cb
from contband.analyses.tracer import DEFAULT_TOL, HarmonicControl
from contband.continuation.options import GENERIC_STEP, StepOptions
from contband.references import duffing_backbone_frequency


def _freq_error(b):
    A, w = b.column("amplitude"), b.column("frequency")
    return np.abs(w / duffing_backbone_frequency(A) - 1.0)


def test_default_auto_delivers_the_tolerance_on_the_duffing_backbone():
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0))
    assert b.success and b.settings["accuracy"]["met"]
    assert b.settings["tol"] == DEFAULT_TOL == 1e-4 and b.settings["criterion"] == "error"
    err = _freq_error(b)
    assert err.max() <= DEFAULT_TOL  # the contract; measured 8.3e-5 (H = 6 at A = 10)
    est = b.column("error_estimate")
    assert np.all(est <= DEFAULT_TOL) and np.all(b.column("tolerance_met") == 1)
    # the estimate (the largest of the relative changes of frequency, amplitude and
    # coefficients) bounds the frequency error, and is it where that dominates (A = 10:
    # measured ratio 1.001)
    assert np.all(err <= 1.05 * est)
    assert abs(err[-1] / est[-1] - 1) < 0.05
    # points verified by re-solving with more harmonics agree with their estimate
    ver = b.column("verified_error")
    assert np.isfinite(ver).sum() >= 3 and np.nanmax(ver) <= DEFAULT_TOL
    # far below the tolerance (< tol/100) a few estimates are extrapolated: within a factor
    # 1.5 of the computed value here (measured), and far below the tolerance either way
    from contband.analyses.tracer import estimate_error
    ext = np.flatnonzero(b.column("error_extrapolated") == 1)
    prob = b.context["holder"]["by_size"][b.points[1].u.size]
    assert 1 <= ext.size <= 10
    for i in ext:
        p = cb.Point(b.points[i].u, b.points[i].lam, b.points[i].tangent)
        assert estimate_error({}, prob, p) <= 3 * est[i] < 1e-6


def test_tighter_tolerance_raises_h_and_still_holds():
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), tol=1e-7)
    assert b.settings["accuracy"]["met"]
    assert _freq_error(b).max() <= 1e-7  # measured 6.7e-8 (H up to 13)
    assert b.column("harmonics").max() > 6


def test_h_max_is_reported_and_points_flagged():
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), tol=1e-6, h_range=(4, 5))
    acc = b.settings["accuracy"]
    assert not acc["met"] and acc["h_max_reached"] and "raise h_max" in acc["note"]
    flags, met = b.column("accuracy_flag"), b.column("tolerance_met")
    assert set(np.unique(flags)) == {0, 1}
    assert np.array_equal(flags == 1, met == 0)
    assert acc["flagged"] == list(np.flatnonzero(flags))
    assert np.all(b.column("error_estimate")[flags == 1] > 1e-6)
    assert np.all(b.column("harmonics")[flags == 1] == 5)


def test_a_harmonic_control_gives_every_setting():
    c = HarmonicControl(h_start=6, h_min=6, h_max=12, tol=1e-6, verify_every=0)
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), harmonics=c)
    assert b.settings["h_min"] == 6 and b.settings["tol"] == 1e-6
    assert not any("verified_error" in p.data for p in b.points)  # no verification
    assert _freq_error(b).max() <= 1e-6 and b.settings["accuracy"]["met"]
    with pytest.raises(cb.ParameterError, match="give its tol there"):
        cb.backbone(cb.Duffing(), (0.01, 1.0), harmonics=c, tol=1e-3)


def test_kl09_criterion_is_available_under_its_own_name():
    # eps2 = 0.1, the paper's setting: H stays at 4, frequency error 1.9e-3 at A = 10
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), eps2=0.1)
    assert b.settings["criterion"] == "eps2" and b.settings["tol"] == 0.1
    assert np.all(b.column("harmonics") == 4) and b.settings["accuracy"]["met"]
    assert 1e-3 < _freq_error(b).max() < 3e-3
    with pytest.raises(cb.ParameterError, match="not both"):
        cb.backbone(cb.Duffing(), (0.01, 1.0), tol=1e-4, eps2=0.1)
    c = HarmonicControl.kl09()
    assert (c.tol, c.criterion, c.h_min, c.h_max) == (0.1, "eps2", 4, 32)


@pytest.mark.parametrize("kw, msg", [
    (dict(tol=0.0), "tol must be a relative tolerance >= 1e-13"),
    (dict(tol=2.0), "tol must be a relative tolerance >= 1e-13 and <= 0.5"),
    (dict(h_min=5, h_start=4), "h_min <= h_start"), (dict(criterion="x"), "criterion"),
    (dict(tol=None), "needs a tolerance"), (dict(verify_every=-1), "verify_every")])
def test_bad_harmonic_control(kw, msg):
    with pytest.raises(cb.ParameterError, match=msg):
        HarmonicControl(**kw)


def test_fixed_count_reports_its_error_estimate_at_some_points_only():
    s = cb.Duffing(c=0.1, force=0.1)
    b = cb.forced_response(s, (0.5, 2.5), harmonics=7)
    est = b.column("error_estimate")
    idx = np.flatnonzero(np.isfinite(est))
    labelled = {i for i, _ in b.special()}
    assert set(idx) == {i for i in range(len(b)) if i % 10 == 0} | labelled | {len(b) - 1}
    assert np.all(est[idx] < 1e-6)  # measured 4.2e-8 at the peak
    assert not b.settings["accuracy"]["checked"] and "tolerance_met" not in b.points[1].data


def test_amplitude_maximum_is_located_exactly():
    s = cb.Duffing(c=0.1, force=0.1)
    b = cb.forced_response(s, (0.5, 2.5), harmonics=7)
    (i, am), = b.special("AM")
    amps = b.column("amplitude")
    assert am.data["amplitude"] >= amps.max() - 1e-15
    # it lies on the upper branch before the upper fold (hardening), where dA/ds = 0:
    # re-solve two close frequencies around it: both amplitudes are lower
    lp1 = b.special("LP")[0]
    assert i < lp1[0] and am.lam < lp1[1].lam
    for dw in (-1e-4, 1e-4):
        r = cb.forced_response(s, (am.lam + dw, am.lam + 2 * dw), harmonics=7, max_points=2)
        assert r.points[0].data["amplitude"] < am.data["amplitude"]
    # it is a maximum of A(s): the neighbouring points along the branch are lower
    assert amps[i - 1] < am.data["amplitude"] and amps[i + 1] < am.data["amplitude"]
    off = cb.forced_response(s, (0.5, 2.5), harmonics=7, amplitude_maximum=False)
    assert not off.special("AM") and len(off.special("LP")) == 2


def test_amplitude_and_time_history_of_any_output():
    s = cb.Duffing(c=0.1, force=0.1)
    b = cb.forced_response(s, (0.5, 1.5), harmonics=5)
    assert np.allclose(cb.amplitude(b, 0), b.column("amplitude"), rtol=1e-14)
    assert np.allclose(cb.amplitude(b, [2.0]), 2 * b.column("amplitude"), rtol=1e-14)
    p = b.points[-1]
    t, y = cb.time_history(p, 0, n_samples=64)
    hb = cb.HarmonicBalance(s, 5)
    t2, q = hb.time_history(p.u, p.lam, 64)
    assert np.allclose(t, t2) and np.allclose(y, q[:, 0], atol=1e-14)
    # a spring elongation of a two-DOF model: q2 - q1, exact from the coefficients
    two = cb.forced_response(
        __import__("contband.systems.coupled_duffing", fromlist=["x"]).CoupledDuffing(
            c=0.05, force=0.05), (0.8, 1.2), harmonics=5)
    el = cb.amplitude(two, [-1.0, 1.0])
    t, yy = cb.time_history(two.points[5], None, n_samples=2000)
    assert yy.shape == (2000, 2)
    assert abs(np.abs(yy[:, 1] - yy[:, 0]).max() - el[5]) <= 1e-5 * el[5]  # sampled max
    with pytest.raises(cb.ParameterError, match="output"):
        cb.amplitude(two, 5)


def test_step_options_partial_override_merges_with_the_analysis_defaults():
    opts = StepOptions(ds_max=0.02)  # failed before: ds = 0.05 > ds_max
    assert opts.ds is None and not opts.complete
    s = cb.Duffing(c=0.1, force=0.1)
    b = cb.forced_response(s, (0.5, 1.0), harmonics=5, step=opts)
    st = b.settings["step"]
    d = cb.defaults("response").step
    # the given bound, the analysis' other defaults, its ds moved inside the new bound
    assert st["ds_max"] == 0.02 and st["ds"] == 0.02 and st["ds_min"] == d.ds_min
    assert st["max_points"] == d.max_points == 1000
    assert np.all(b.column("ds")[1:] <= 0.02 + 1e-15)
    # merged() keeps given values, fills the rest, and widens default bounds around them
    m = StepOptions(ds=0.3).merged(d)
    assert (m.ds, m.ds_max, m.ds_min) == (0.3, 0.3, d.ds_min)
    assert StepOptions().merged() == GENERIC_STEP and GENERIC_STEP.complete
    assert StepOptions(max_points=7).merged(d) == dataclasses.replace(d, max_points=7)
    with pytest.raises(cb.ParameterError, match="ds_min <= ds <= ds_max"):
        StepOptions(ds=0.5, ds_max=0.1)
    with pytest.raises(cb.ParameterError, match="max_points"):
        StepOptions(max_points=0)


def test_one_documented_set_of_defaults_per_analysis():
    for name in ("backbone", "response", "parameter", "fold"):
        d = cb.defaults(name)
        assert d.step.complete and d.tol == DEFAULT_TOL and d.h_range == (4, 32)
    # one default for every analysis: the accuracy contract (issue 16)
    assert all(cb.defaults(n).harmonics == "auto" for n in ("backbone", "response",
                                                             "parameter", "fold"))
    b = cb.backbone(cb.Duffing(), (0.01, 1.0), harmonics=5)
    assert b.settings["step"] == dataclasses.asdict(cb.defaults("backbone").step)
    with pytest.raises(cb.ParameterError, match="unknown analysis"):
        cb.defaults("sweep")


@pytest.mark.slow
def test_default_auto_finds_the_internal_resonance_of_the_string():
    """Reduced smoke version of bench_accuracy.py --string (48 elements there).

    With eps2 = 0.1 ([KL09]) the backbone stays at H = 4 and is smooth; the default contract
    raises H before the 1:3 internal resonance and finds the fold and branch points of the
    H-converged branch (docs/stability.md, 24 elements, H = 16: LP 0.013605, BP 0.013471).
    """
    s = cb.VacuumString(velocity=0.5, n_elements=24)
    # by default the backbone ends at the fold the resonance causes, naming it (issue 16)
    end = cb.backbone(s, (0.0, 0.016), max_points=34)
    assert end.status is cb.Status.INTERNAL_RESONANCE and end.points[-1].label == "LP"
    res = end.settings["resonance"]
    assert (res["harmonic"], res["mode"]) == (3, 3) and "--resonance follow" in end.message
    b = cb.backbone(s, (0.0, 0.016), max_points=34, resonance="follow")
    assert b.settings["accuracy"]["met"] and b.column("harmonics").max() >= 12
    (_, lp), = b.special("LP")
    assert end.points[-1].data["amplitude"] == lp.data["amplitude"]
    bps = b.special("BP")
    assert len(bps) == 2 and bps[0][0] < b.special("LP")[0][0] < bps[1][0]
    # measured: 1e-5 (LP), 2e-5 (BP) relative to the H = 16 table, which is rounded to 6 digits
    assert lp.data["amplitude"] == pytest.approx(0.013605, rel=1e-4)
    assert bps[0][1].data["amplitude"] == pytest.approx(0.013471, rel=1e-4)
    kl = cb.backbone(s, (0.0, 0.016), eps2=0.1, max_points=34)
    assert not kl.special("LP") and not kl.special("BP") and kl.column("harmonics").max() == 4


def test_a_supercritical_start_takes_the_tolerance_too():
    """``backbone(start="rotating_wave", tol=...)`` tightens the contract as below V = 1
    (it used to be refused, while supercritical_backbone took it)."""
    s = cb.VacuumString(velocity=1.5, n_elements=8)
    loose = cb.backbone(s, (0.002, 0.006), start="rotating_wave")
    tight = cb.backbone(s, (0.002, 0.006), start="rotating_wave", tol=1e-7)
    assert tight.settings["accuracy"]["tol"] == 1e-7 and tight.settings["accuracy"]["met"]
    # measured 7.5e-9 with H up to 10, against 4.1e-7 with H up to 8 at the default 1e-4
    assert tight.column("error_estimate").max() <= 1e-7
    assert tight.column("harmonics").max() > loose.column("harmonics").max()
