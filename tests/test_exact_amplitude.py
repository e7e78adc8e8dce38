"""Fixed-amplitude continuation holds the *reported* amplitude max|q_r| (issue 12 item 2).

Also: the amplitude itself (grid search + Newton, every near-maximal candidate refined),
its envelope-theorem gradient, and continuation that stops at the bound of the
parameter's allowed range instead of raising (issue 8, sweeps).
"""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband.analyses.amplitude import peak_gradient, peak_location, span_peak
from contband.analyses.problems import FreeParameter
from contband.continuation.branch import Point
from contband.discretizations.harmonic_balance import synthesize


def _series(rng, h, m=1):
    decay = np.concatenate([[1.0], np.repeat(1.0 / np.arange(1, h + 1) ** 2, 2)])
    return rng.normal(size=(2 * h + 1, m)) * decay[:, None]


@pytest.mark.parametrize("h", [1, 4, 16])
def test_peak_is_exact_and_its_gradient_is_the_envelope_derivative(h):
    X = _series(np.random.default_rng(h), h, 6)
    value, tau, sign = peak_location(X)
    # the maximiser is stationary and no sample of a fine grid exceeds the value
    slope = [synthesize(X[:, c], tau[c], 1) for c in range(6)]
    assert np.abs(slope).max() <= 1e-12 * np.abs(X).max() * h
    fine = np.abs(synthesize(X, np.linspace(0, 2 * np.pi, 100_001))).max(axis=0)
    assert np.all(fine <= value * (1 + 1e-14)) and np.all(value - fine <= 1e-8 * value)
    assert np.allclose(sign * synthesize(X, tau).diagonal(), value, rtol=1e-14)
    x = X[:, 0]
    _, grad = peak_gradient(x)
    eps = 1e-6
    fd = np.array([(peak_location(x + eps * e)[0] - peak_location(x - eps * e)[0]) / (2 * eps)
                   for e in np.eye(x.size)])
    assert np.abs(fd - grad).max() <= 5e-8  # measured 8e-11, 2e-10, 5e-10 (h = 1, 4, 16)
    assert span_peak(X, [1, 4]) == max(value[1], value[4])


@pytest.mark.parametrize("d", [1e-3, 1e-7, -1e-7, -1e-3])
def test_peak_finds_the_global_maximum_of_two_nearly_equal_ones(d):
    # q = cos 2t + d cos t: maxima 1 + d at t = 0 and 1 - d at t = pi (|q| there)
    X = np.zeros(5)
    X[3], X[1] = 1.0, d
    value, tau, sign = peak_location(X)
    assert abs(value - (1 + abs(d))) <= 1e-15
    assert np.isclose(np.cos(tau), np.sign(d)) and sign == 1.0


def test_fixed_amplitude_holds_the_reported_amplitude_asymmetric_duffing():
    # the old condition q_r(0) - mean = a let the reported amplitude drift to 0.978 here
    br = cb.parameter_continuation(cb.Duffing(k2=0.5), "k3", (1.0, 3.0), amplitude=1.0)
    assert br.success and len(br) > 8
    amp = br.column("amplitude")
    # measured 2.2e-16 (one ulp): Newton leaves O(tol^2) in the amplitude condition
    assert np.abs(amp - 1.0).max() <= 1e-13
    assert br.settings["fixed"] == "amplitude"


def test_fixed_amplitude_through_a_jump_of_the_maximiser():
    """k2 from -0.4 to 0.4: max|q| moves from the positive to the negative extreme at k2 = 0.

    x -> -x maps k2 -> -k2 and keeps max|x|, so the frequency must be even in k2: an
    independent check that the held quantity is max|x| and not an extreme of one sign.
    """
    br = cb.parameter_continuation(cb.Duffing(k2=-0.4), "k2", (-0.4, 0.4), amplitude=1.0,
                                   harmonics=8, report_at=(-0.25, 0.25))
    assert br.success
    assert np.abs(br.column("amplitude") - 1.0).max() <= 1e-13  # measured 2.2e-16
    signs = [peak_location(p.data["_x"][:, 0])[2] for p in br.points]
    assert signs[0] == 1.0 and signs[-1] == -1.0  # the maximiser did jump
    uz = {round(p.lam, 12): p.data["F"] for p in br.points if p.label == "UZ"}
    assert set(uz) == {-0.25, 0.25}
    assert abs(uz[-0.25] - uz[0.25]) <= 1e-13  # measured 2.2e-16
    assert abs(br.points[0].data["F"] - br.points[-1].data["F"]) <= 1e-13


def test_fixed_amplitude_string_holds_midspan_amplitude():
    s = cb.VacuumString(n_elements=6)
    br = cb.parameter_continuation(s, "velocity", (0.0, 0.6), amplitude=0.005, harmonics=4)
    assert br.success and len(br) > 5
    amp = br.column("amplitude")
    # issue 8 must-show: 1e-8; measured 2.2e-16
    assert np.abs(amp / 0.005 - 1.0).max() <= 1e-13
    assert np.all(br.column("amplitude_span") >= amp * (1 - 1e-14))
    # independent of the continuation: the mid-span w of the stored coefficients
    for p in br.points[:: max(1, len(br) // 4)]:
        w_mid = p.data["_x"][:, s.amplitude_dof()]
        fine = np.abs(synthesize(w_mid, np.linspace(0, 2 * np.pi, 40_001))).max()
        assert abs(fine / s.p["length"] - 0.005) <= 1e-8 * 0.005


def test_free_parameter_amplitude_row_against_finite_differences():
    sysm = cb.Duffing(k2=0.5)
    hb = cb.HarmonicBalance(sysm, 4)
    rng = np.random.default_rng(2)
    psi = _series(rng, 4).ravel()
    u = np.concatenate([psi, [1.2, 0.01]])
    prob = FreeParameter(hb, "k3", 1.3, 0, 1.2, 1.0)
    j_u, _ = prob.jacobian(u, 1.0)
    j_u = j_u.toarray() if sp.issparse(j_u) else j_u
    eps = 1e-6
    fd = np.array([(prob.residual(u + eps * e, 1.0)[-1] - prob.residual(u - eps * e, 1.0)[-1])
                   / (2 * eps) for e in np.eye(u.size)])
    assert np.abs(fd - j_u[-1]).max() <= 1e-8  # measured 1.1e-10


class _Circle:
    """x^2 + lam^2 = 1 with lam restricted to [-0.5, 2]: the branch turns at lam = 1."""

    size = 1
    lam_bounds = (-0.5, 2.0)

    def residual(self, u, lam):
        if not -0.5 <= lam <= 2.0:
            raise AssertionError(f"evaluated outside the domain at lam = {lam}")
        return np.array([u[0] ** 2 + lam ** 2 - 1.0])

    def jacobian(self, u, lam):
        return np.array([[2 * u[0]]]), np.array([2 * lam])

    def scale(self, u):
        return np.ones(2)


@pytest.mark.parametrize("continuer", [cb.PseudoArclength, cb.NaturalParameter])
def test_continuation_lands_on_the_domain_bound(continuer):
    cont = continuer(step=cb.StepOptions(ds=0.1, ds_max=0.3), events=[])
    br = cont.run(_Circle(), np.array([0.9]), 0.0, direction=1.0 if continuer is
                  cb.PseudoArclength else -1.0)
    assert br.status is cb.Status.LEFT_DOMAIN
    last = br.points[-1]
    assert last.label == "EP" and last.lam == -0.5
    assert abs(last.u[0] ** 2 + 0.25 - 1.0) <= 1e-12
    if continuer is cb.PseudoArclength:  # it passed the fold at lam = 1 and came back
        assert br.lam.max() > 0.99 and last.u[0] < 0


def test_sweep_stops_at_the_bound_of_the_allowed_range():
    # V = 0 is the lower bound of velocity: the sweep ends exactly there (it used to raise
    # "velocity = -0.026 is outside the allowed range" and lose every point)
    s = cb.VacuumString(n_elements=6)
    br = cb.parameter_continuation(s, "velocity", (0.3, 0.0), amplitude=0.005, harmonics=4)
    assert br.success and br.points[-1].lam == 0.0 and br.points[-1].label == "EP"
    assert np.abs(br.column("amplitude") / 0.005 - 1).max() <= 1e-13


def test_land_requires_the_bound_ahead_within_the_step():
    cont = cb.PseudoArclength(events=[])
    p = Point(np.array([1.0]), 0.0, np.array([0.0, 1.0]))
    assert cont._land(_Circle(), p, -0.5, 0.1, np.ones(2))[0] is None  # behind
    assert cont._land(_Circle(), p, 2.0, 0.1, np.ones(2))[0] is None  # too far


@pytest.mark.slow
def test_raising_harmonics_does_not_jump_back_along_the_branch():
    """The band in air at fixed A/L = 0.01 continued in V from 0 ([KL09] Fig. 8) under
    eps2 = 0.1: at V = 0.9965 raising H from 6 to 8 re-converged the point onto an earlier
    part of the 8-harmonic branch (V = 0.967, behind the previous point), and the
    continuation then retraced the branch (V reversed without a fold). The tracer now
    raises H at the previous point instead, and the branch passes V = 1."""
    from contband.paper.surfaces import continuous_length
    from contband.systems.fluid.band import BandInAir

    report = [0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 0.99, 1.01, 1.03, 1.05, 1.1, 1.2, 1.3, 1.4]
    br = cb.parameter_continuation(BandInAir(), "velocity", (0.0, 1.5), amplitude=0.01,
                                   eps2=0.1, max_points=45, report_at=report)
    lam = br.column("lam")
    k = continuous_length(br)
    # measured: without the fix the first reversal is at point 28, V = 0.99645 (H 6 -> 8)
    assert lam[:k].max() > 1.02 and k > 35
    assert np.allclose(br.column("amplitude"), 0.01, rtol=1e-9)
