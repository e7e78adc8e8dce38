"""The tutorial study (docs/tutorial.md) runs and gives the results the text describes."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import contband

RUN = Path(__file__).resolve().parents[1] / "studies" / "tutorial_two_dof" / "run.py"


def _module():
    spec = importlib.util.spec_from_file_location("tutorial_two_dof_run", RUN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def tutorial():
    mod = _module()
    return mod, mod.main()  # the tutorial's own settings (harmonics="auto"): about 2 s


def test_tangent_matches_finite_differences(tutorial):
    mod, _ = tutorial
    # the difference step's rounding (the tutorial prints 9.3e-11): a tangent error of
    # 1e-6 of any term would show here by orders of magnitude
    assert mod.check_tangent(mod.TwoMass()) < 1e-9


def test_linear_modes_are_the_closed_form(tutorial):
    mod, _ = tutorial
    # k_i = m_i = 1, k_c = 0.5: omega^2 = 1 (in phase) and 1 + 2 k_c = 2 (out of phase)
    omega = contband.linear_modes(mod.TwoMass()).omega
    np.testing.assert_allclose(omega, [1.0, np.sqrt(2.0)], rtol=1e-14)


def test_backbone_starts_at_lowest_linear_frequency(tutorial):
    mod, br = tutorial
    bb = br["backbone"]
    assert bb.success
    freq = bb.column("frequency")
    assert freq[0] == pytest.approx(1.0, abs=1e-15)  # the linear limit (A = 0)
    # first computed point, A = 1e-3: d omega = 3 k3 A^2 / 16 (one-term balance of the
    # mass-1 Duffing term, mode (1, 1) of modal mass 2: 1.875e-7, the tutorial's "2e-7";
    # measured 1.8749991e-7, the rest is O(A^4))
    assert bb.column("amplitude")[1] == pytest.approx(1e-3, rel=1e-12)
    assert freq[1] - 1.0 == pytest.approx(3 * 1e-6 / 8 / 2, rel=1e-4)
    assert np.all(np.diff(freq[1:]) > 0)  # hardening: omega grows with amplitude
    assert bb.column("amplitude")[-1] == pytest.approx(1.0, rel=1e-13)
    # the accuracy contract: every estimate below the default 1e-4, H 4 -> 5 (an odd
    # solution: odd counts)
    assert np.nanmax(bb.column("error_estimate")) < 1e-4 and bb.settings["accuracy"]["met"]
    assert bb.column("harmonics").max() == 5
    # conservative system: the EPMC damping converges to zero (measured 1e-16)
    assert np.max(np.abs(bb.column("xi"))) < 1e-12


def test_forced_response_has_two_folds_bracketing_the_backbone(tutorial):
    _, br = tutorial
    fr = br["response"]
    assert fr.success
    folds = fr.special("LP")
    assert len(folds) == 2
    (i_am, am), = fr.special("AM")  # the amplitude maximum, just before the upper fold
    assert i_am < folds[0][0] and am.data["amplitude"] > folds[0][1].data["amplitude"]
    (_, upper), (_, lower) = folds
    assert all(p.data["location_converged"] == 1.0 for _, p in folds)
    # the jump-down fold lies next to the backbone at the same amplitude
    bb = br["backbone"]
    w_bb = np.interp(upper.data["amplitude"], bb.column("amplitude"), bb.column("frequency"))
    assert abs(upper.data["frequency"] - w_bb) < 0.01
    # the anti-resonance of mass 1, omega^2 = (k2 + kc) / m2 = 1.5: the smallest amplitude
    # on the branch is within a step of it
    f, a = fr.column("frequency"), fr.column("amplitude")
    i = int(np.argmin(a))
    assert f[i - 1] < np.sqrt(1.5) < f[i + 1]


def test_force_sweep_is_an_s_curve(tutorial):
    _, br = tutorial
    sw = br["force_sweep"]
    assert sw.success
    (i1, f1), (i2, f2) = sw.special("LP")
    # up in F to the first fold, back to the second, up again: three solutions between
    assert i1 < i2 and f2.lam < f1.lam
    lam = sw.column("lam")
    assert np.all(np.diff(lam[: i1 + 1]) > 0) and np.all(np.diff(lam[i2:]) > 0)
    assert np.all(np.diff(lam[i1 + 1: i2]) < 0)


def test_archive_round_trip(tutorial):
    mod, br = tutorial
    tables = contband.load(mod.OUTPUT / "two_mass.h5")
    assert set(tables) == {"backbone", "response", "force_sweep"}
    for name, b in br.items():
        np.testing.assert_allclose(tables[name]["amplitude"], b.column("amplitude"))
        assert [p.label for _, p in tables[name].special()] == [p.label for _, p in b.special()]


def _jacobian_errors(hb, x, omega):
    """The tutorial's check: relative errors of J_x and dR/domega against differences."""
    ev = hb.evaluate(x, omega, jacobian=True)
    h = 1e-6
    fd = np.column_stack([(hb.evaluate(x + h * e, omega).residual
                           - hb.evaluate(x - h * e, omega).residual) / (2 * h)
                          for e in np.eye(hb.size)])
    err = np.max(np.abs(ev.jac_x - fd)) / np.max(np.abs(fd))
    fdw = (hb.evaluate(x, omega + h).residual - hb.evaluate(x, omega - h).residual) / (2 * h)
    return err, np.max(np.abs(ev.dr_domega - fdw)) / np.max(np.abs(fdw))


def test_hb_jacobian_check_of_the_tutorial(tutorial):
    # docs/tutorial.md section 3, the second snippet: prints 1.1e-11 and 7.9e-11
    mod, _ = tutorial
    hb = contband.HarmonicBalance(mod.TwoMass(c=0.02, force=0.05), n_harmonics=3)
    x, omega = 0.3 * np.random.default_rng(1).normal(size=hb.size), 1.1
    err, err_w = _jacobian_errors(hb, x, omega)
    # rounding errors of the differences (printed 1.1e-11 and 7.9e-11): an error of 1e-6
    # in any term would show by orders of magnitude
    assert err < 1e-9 and err_w < 1e-9


@pytest.mark.regression
def test_regression_pin_the_tutorials_printed_values(tutorial):
    """The values docs/tutorial.md prints: this code's output, no independent reference
    (the tests above check the same results against closed forms and each other)."""
    mod, br = tutorial
    bb, fr, sw = br["backbone"], br["response"], br["force_sweep"]
    assert len(bb) == 28 and bb.column("harmonics").max() == 5  # "28 points", H 4 -> 5
    assert round(bb.column("frequency")[-1], 3) == 1.116  # "omega = 1.116 at A = 1"
    # "25 1.0786... 0.733..." and "37 1.0489... 0.329...", the maximum at 22
    folds = fr.special("LP")
    assert [i for i, _ in folds] == [25, 37]
    (i_am, am), = fr.special("AM")
    assert i_am == 22
    assert f"{am.data['frequency']:.4f} {am.data['amplitude']:.3f}" == "1.0777 0.739"
    (_, upper), (_, lower) = folds
    assert f"{upper.data['frequency']:.4f} {upper.data['amplitude']:.3f}" == "1.0786 0.733"
    assert f"{lower.data['frequency']:.4f} {lower.data['amplitude']:.3f}" == "1.0489 0.329"
    assert [round(p.lam, 4) for _, p in sw.special("LP")] == [0.0938, 0.0428]
    # the printed difference checks, to within a factor 3 (they depend on the
    # floating-point library; measured here exactly these)
    assert 9.3e-11 / 3 < mod.check_tangent(mod.TwoMass()) < 3 * 9.3e-11
    hb = contband.HarmonicBalance(mod.TwoMass(c=0.02, force=0.05), n_harmonics=3)
    x, omega = 0.3 * np.random.default_rng(1).normal(size=hb.size), 1.1
    err, err_w = _jacobian_errors(hb, x, omega)
    assert 1.1e-11 / 3 < err < 3 * 1.1e-11 and 7.9e-11 / 3 < err_w < 3 * 7.9e-11
