"""Duffing: backbone against the exact elliptic-integral frequency, forced response folds."""

import numpy as np
import pytest

import contband as cb
from contband.references import duffing_backbone_frequency


def test_backbone_h15_matches_elliptic_integral():
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), harmonics=15)
    assert b.success, b.message
    A, w = b.column("amplitude"), b.column("frequency")
    # measured 4.4e-16 and 2.2e-16
    assert A[0] == pytest.approx(0.01, rel=1e-13) and A[-1] == pytest.approx(10.0, rel=1e-13)
    err = np.abs(w / duffing_backbone_frequency(A) - 1.0)
    assert err.max() <= 1e-9, err.max()  # measured 1.1e-11 (the H = 15 truncation at A = 10)
    # the EPMC damping of a conservative system vanishes: measured 5.7e-16
    assert np.max(np.abs(b.column("xi"))) < 1e-13


def test_backbone_adaptive_raises_h_and_meets_tolerance():
    tol = 1e-6
    b = cb.backbone(cb.Duffing(k3=1.0), (0.01, 10.0), harmonics="auto", eps2=tol)
    assert b.success, b.message
    h = b.column("harmonics")
    assert h[0] == 4 and h[-1] > 4
    assert np.all(np.diff(h[b.column("amplitude") > 0]) >= 0)  # grows with amplitude here
    assert b.column("epsilon2").max() <= tol
    # the estimate tracks the true error: frequency error below the coefficient bound
    # (measured 1.6e-7 for eps2 <= 7.5e-7)
    err = np.abs(b.column("frequency") / duffing_backbone_frequency(b.column("amplitude")) - 1)
    assert err.max() < tol


def test_eps2_decreases_with_harmonics_and_is_zero_for_linear():
    errs = []
    for h in (3, 5, 7, 9):
        b = cb.backbone(cb.Duffing(k3=1.0), (1.0, 3.0), harmonics=h)
        p = b.points[-1]
        errs.append(p.data["epsilon2"])
    assert all(e1 < e0 for e0, e1 in zip(errs, errs[1:]))
    lin = cb.backbone(cb.Duffing(k3=0.0), (0.1, 1.0), harmonics=4)
    # at a fixed H the estimates are recorded at the first, last, labelled and every 10th
    # point only (NaN elsewhere: they cost a solve with more harmonics)
    e2, est = lin.column("epsilon2"), lin.column("error_estimate")
    assert np.isfinite(e2).sum() >= 2 and np.all(e2[np.isfinite(e2)] == 0.0)
    assert np.all(est[np.isfinite(est)] == 0.0)
    assert np.allclose(lin.column("frequency"), 1.0, rtol=1e-12)


def test_forced_response_passes_and_locates_both_folds():
    sysm = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    b = cb.forced_response(sysm, (0.5, 2.5), harmonics=7)
    assert b.success, b.message
    folds = b.special("LP")
    assert len(folds) == 2
    w = b.lam
    hb = cb.HarmonicBalance(sysm, 7)
    for i, p in folds:
        # a fold is an extremum of omega along the branch ...
        nb = w[max(i - 3, 0): i + 4]
        assert p.lam == pytest.approx(nb.max() if i == folds[0][0] else nb.min(), abs=1e-12)
        # ... where dR/dx is singular and the tangent has no omega component
        # (measured |t_omega| <= 3.0e-16, sigma_min / sigma_max <= 2.1e-15)
        assert abs(p.tangent[-1]) < 5e-14
        s = np.linalg.svd(hb.evaluate(p.u, p.lam, jacobian=True).jac_x, compute_uv=False)
        assert s[-1] / s[0] < 2e-13
    # upper fold at higher frequency and amplitude than the lower one (hardening)
    (i1, p1), (i2, p2) = folds
    assert p1.lam > p2.lam and p1.data["amplitude"] > p2.data["amplitude"]
    # the branch ends exactly at the end of the range
    assert b.points[-1].lam == pytest.approx(2.5, abs=1e-12)


def test_forced_response_agrees_with_time_integration():
    from scipy.integrate import solve_ivp

    sysm = cb.Duffing(c=0.1, k3=1.0, force=0.1)
    b = cb.forced_response(sysm, (0.5, 1.15), harmonics=15)
    p = b.points[-1]
    hb = cb.HarmonicBalance(sysm, 15)
    t, q = hb.time_history(p.u, p.lam, 64)
    _, qd = t, p.lam * cb.discretizations.harmonic_balance.synthesize(
        hb.coefficients(p.u), p.lam * t, 1)

    def rhs(tt, y):
        return [y[1], 0.1 * np.cos(p.lam * tt) - 0.1 * y[1] - y[0] - y[0] ** 3]

    period = 2 * np.pi / p.lam
    sol = solve_ivp(rhs, (0, period), [q[0, 0], qd[0, 0]], rtol=1e-12, atol=1e-13,
                    t_eval=t, method="DOP853")
    assert np.max(np.abs(sol.y[0] - q[:, 0])) < 1e-10 * np.max(np.abs(q))  # measured 1.0e-12
