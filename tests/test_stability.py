"""Floquet stability by Hill's method, bifurcation detection and branch switching (issue 4)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import contband as cb
from contband.analyses.stability import floquet
from contband.analyses.switching import period_doubled_branch, switch_branch
from contband.discretizations.harmonic_balance import synthesize


def monodromy_multipliers(c, k, k3, force, omega, X):
    """Independent check: variational equations integrated over one period."""
    def rhs(t, y):
        x, v = y[0], y[1]
        phi = y[2:].reshape(2, 2)
        a = np.array([[0.0, 1.0], [-k - 3 * k3 * x * x, -c]])
        return np.concatenate([[v, force * np.cos(omega * t) - c * v - k * x - k3 * x**3],
                               (a @ phi).ravel()])
    y0 = np.concatenate([[synthesize(X, 0.0)[0], omega * synthesize(X, 0.0, 1)[0]],
                         np.eye(2).ravel()])
    sol = solve_ivp(rhs, (0, 2 * np.pi / omega), y0, rtol=1e-12, atol=1e-14, method="DOP853")
    return np.linalg.eigvals(sol.y[2:, -1].reshape(2, 2))


@pytest.fixture(scope="module")
def duffing_frf():
    return cb.forced_response(cb.Duffing(c=0.1, k3=1.0, force=0.1), (0.5, 2.5), harmonics=20,
                              stability=True)


@pytest.mark.parametrize("criterion", ["eigenvector", "imaginary"])
def test_hill_multipliers_match_monodromy(duffing_frf, criterion):
    b = duffing_frf
    hb = cb.HarmonicBalance(cb.Duffing(c=0.1, k3=1.0, force=0.1), 20)
    lp = [i for i, _ in b.special("LP")]
    for i in (3, lp[0] - 2, lp[0] + 2, (lp[0] + lp[1]) // 2, lp[1] + 2, len(b) - 3):
        p = b.points[i]
        fl = floquet(hb, p.u, p.lam, criterion=criterion)
        ref = monodromy_multipliers(0.1, 1.0, 1.0, 0.1, p.lam, hb.coefficients(p.u))
        # measured 2.2e-13 (both criteria; the integration's rtol is 1e-12)
        assert np.abs(np.sort_complex(fl.multipliers) - np.sort_complex(ref)).max() <= 2e-11
        # Liouville: the product of the multipliers is exp(-c T); measured 2.2e-14
        assert np.prod(fl.multipliers).real == pytest.approx(np.exp(-0.1 * 2 * np.pi / p.lam),
                                                             rel=2e-12)


def test_stability_changes_exactly_at_the_folds(duffing_frf):
    b = duffing_frf
    st = b.column("stable")
    lp = [i for i, _ in b.special("LP")]
    assert len(lp) == 2
    changes = np.flatnonzero(np.diff(st) != 0)
    # the unstable middle branch lies strictly between the two folds
    assert np.all(st[lp[0] + 1: lp[1]] == 0)
    assert np.all(st[: lp[0]] == 1) and np.all(st[lp[1] + 1:] == 1)
    assert all(lp[0] <= c <= lp[1] for c in changes)
    # at the located folds a real multiplier sits at +1: measured |mu_max - 1| <= 3.8e-13
    for i in lp:
        assert abs(b.points[i].data["max_multiplier"] - 1) <= 1e-10


@pytest.fixture(scope="module")
def ueda():
    # x'' + 0.05 x' + x^3 = F cos t: symmetric solutions break symmetry (BP), the
    # asymmetric ones period-double
    sysm = cb.Duffing(k=0.0, c=0.05, k3=1.0, force=0.05)
    primary = cb.parameter_continuation(sysm, "force", (0.05, 4.0), frequency=1.0,
                                        harmonics=24, stability=True)
    return primary, switch_branch(primary, label="BP")


def test_symmetry_breaking_branch_point_and_switch(ueda):
    primary, secondary = ueda
    assert len(primary.special("BP")) >= 1
    # the primary branch is symmetric (no even harmonics), the secondary one is not
    x_prim = primary.points[-1].data["_x"]
    x_sec = secondary.points[min(5, len(secondary) - 1)].data["_x"]
    assert abs(x_prim[0, 0]) < 1e-10 and abs(x_sec[0, 0]) > 1e-3


def test_period_doubling_detected_where_time_integration_shows_it(ueda):
    _, secondary = ueda
    pds = secondary.special("PD")
    assert pds, "no period doubling found on the asymmetric branch"
    i, p = pds[0]
    hb = cb.HarmonicBalance(cb.Duffing(k=0.0, c=0.05, k3=1.0, force=p.lam), 24)
    X = hb.coefficients(p.u)
    mu = monodromy_multipliers(0.05, 0.0, 1.0, p.lam, 1.0, X)
    # a multiplier of the independently integrated monodromy matrix sits at -1
    # measured 5.6e-7: the PD is located where |mu| crosses 1 + 1e-6 (the count threshold)
    assert np.min(np.abs(mu + 1.0)) < 1e-5
    # and the period-doubled branch is followed: odd harmonics of omega/2 appear
    d = period_doubled_branch(secondary, i, max_points=25)
    assert len(d) > 10
    odd = max(np.abs(q.data["_x"][1:3]).max() for q in d.points[3:])
    assert odd > 1e-3
    # base frequency omega / 2: the solution has period 2T, not T (time integration)
    q = max(d.points[3:], key=lambda r: np.abs(r.data["_x"][1:3]).max())
    assert q.data["frequency"] == pytest.approx(0.5)
    X2 = q.data["_x"]
    y0 = [synthesize(X2, 0.0)[0], 0.5 * synthesize(X2, 0.0, 1)[0]]

    def rhs(t, y):
        return [y[1], q.lam * np.cos(t) - 0.05 * y[1] - y[0] ** 3]

    sol = solve_ivp(rhs, (0, 4 * np.pi), y0, rtol=1e-12, atol=1e-13, t_eval=[2 * np.pi, 4 * np.pi],
                    method="DOP853")
    assert np.abs(sol.y[:, 1] - y0).max() < 1e-6 * np.abs(X2).max()
    assert np.abs(sol.y[:, 0] - y0).max() > 100 * np.abs(sol.y[:, 1] - y0).max()


@pytest.mark.regression
def test_regression_pin_ueda_bifurcations(ueda):
    """docs/stability.md: BP at F = 2.26, PD at 3.11 and 3.30 (this code's values 2.2577,
    3.1125, 3.3027; that they are a BP and PDs is checked above, by the symmetry of the
    branches and the monodromy multiplier at -1)."""
    primary, secondary = ueda
    assert round(primary.special("BP")[0][1].lam, 2) == 2.26
    assert [round(q.lam, 2) for _, q in secondary.special("PD")[:2]] == [3.11, 3.30]


def test_nnm_localization_pitchfork_and_localized_branch():
    """Out-of-phase NNM of two coupled Duffing oscillators: pitchfork to localized modes.

    One-harmonic balance of x1 = -x2 = A cos(wt) gives the branch point where the
    symmetric direction (1, 1) becomes singular: A^2 = 4 kc / 3 (higher harmonics shift
    it slightly).
    """
    from contband.systems.coupled_duffing import CoupledDuffing

    kc = 0.1
    # one harmonic: the balance above is exact, A = sqrt(4 kc / 3). A branch point makes
    # the corrector's matrix singular there: full Newton (the default for so few unknowns)
    # factorizes at the iterates and stops short of it (measured: 1.9e-6 of the step,
    # flagged; 4.7e-8 low); chord steps keep the factorization of the point before it and
    # converge, so the bisection reaches locate_tol (8.8e-10 low)
    b1 = cb.backbone(CoupledDuffing(kc=kc), (0.01, 3.0), mode=2, harmonics=1, ref_dof=0)
    (_, p1), = b1.special("BP")
    assert p1.data["amplitude"] == pytest.approx(np.sqrt(4 * kc / 3), rel=5e-6)
    assert p1.data["location_converged"] == 0.0 and p1.data["location_error"] < 1e-4
    assert [r["kind"] for r in b1.issues] == ["location_not_converged"]
    b1 = cb.backbone(CoupledDuffing(kc=kc), (0.01, 3.0), mode=2, harmonics=1, ref_dof=0,
                     newton=cb.NewtonOptions(chord=True))
    (_, p1), = b1.special("BP")
    assert p1.data["amplitude"] == pytest.approx(np.sqrt(4 * kc / 3), rel=1e-7)
    assert p1.data["location_converged"] == 1.0 and not b1.issues
    b = cb.backbone(CoupledDuffing(kc=kc), (0.01, 3.0), mode=2, harmonics=9, stability=True,
                    ref_dof=0)
    bps = b.special("BP")
    assert len(bps) == 1
    i, p = bps[0]
    # nine harmonics move it by less than the location error: measured +3.0e-7
    assert p.data["amplitude"] == pytest.approx(np.sqrt(4 * kc / 3), rel=3e-5)
    n_unst = b.column("n_unstable")
    assert np.all(n_unst[:i] == 0) and np.all(n_unst[i + 1:] >= 1)  # stability exchange
    loc = switch_branch(b, label="BP", max_points=60)
    X = loc.points[-1].data["_x"]
    # localized: one oscillator carries the motion
    assert np.abs(X[:, 1]).sum() < 0.1 * np.abs(X[:, 0]).sum()
    assert abs(loc.points[-1].data["xi"]) < 1e-9  # conservative family


NS_MODEL = dict(kc=0.1, force=0.1, c=0.02)


@pytest.fixture(scope="module")
def ns_response():
    from contband.systems.coupled_duffing import CoupledDuffing

    return cb.forced_response(CoupledDuffing(**NS_MODEL), (0.8, 2.0), harmonics=9,
                              stability=True)


def test_neimark_sacker_detected_and_confirmed_by_monodromy(ns_response):
    from contband.systems.coupled_duffing import CoupledDuffing

    kc, F, c = NS_MODEL["kc"], NS_MODEL["force"], NS_MODEL["c"]
    sysm = CoupledDuffing(**NS_MODEL)
    b = ns_response
    ns = b.special("NS")
    assert len(ns) >= 2  # the quasi-periodic window opens and closes
    i, p = ns[0]
    assert b.points[i + 1].data["n_unstable"] == 2  # a complex pair left the circle
    hb = cb.HarmonicBalance(sysm, 9)
    X = hb.coefficients(p.u)
    w = p.lam

    def rhs(t, y):
        x, v, phi = y[:2], y[2:4], y[4:].reshape(4, 4)
        f = np.array([F * np.cos(w * t), 0.0])
        k = np.array([[1 + kc, -kc], [-kc, 1 + kc]])
        acc = f - c * v - k @ x - x**3
        a = np.block([[np.zeros((2, 2)), np.eye(2)], [-k - np.diag(3 * x**2), -c * np.eye(2)]])
        return np.concatenate([v, acc, (a @ phi).ravel()])

    y0 = np.concatenate([synthesize(X, 0.0), w * synthesize(X, 0.0, 1), np.eye(4).ravel()])
    sol = solve_ivp(rhs, (0, 2 * np.pi / w), y0, rtol=1e-12, atol=1e-14, method="DOP853")
    mu = np.linalg.eigvals(sol.y[4:, -1].reshape(4, 4))
    crit = mu[np.argmin(np.abs(np.abs(mu) - 1))]
    # on the unit circle at the located point (measured 1.0e-6: located where |mu| crosses
    # 1 + 1e-6, the count threshold)
    assert abs(abs(crit) - 1) < 1e-5
    assert 0.1 < abs(np.angle(crit)) < np.pi - 0.1  # complex: Neimark-Sacker


def test_distinct_classes_fills_in_repeated_multipliers():
    from contband.analyses.stability import _distinct_classes

    # omega = 2: i, 3i and -i are shifted copies of one class (3i - i = i omega); a system
    # with exactly these exponents has a triple multiplier -1, kept as such (and warned)
    lam, filled = _distinct_classes(np.array([1j, 3j, -1j]), 2.0, 3)
    assert filled == 2 and np.allclose(np.exp(lam * np.pi), -1.0)
    lam, filled = _distinct_classes(np.array([1j, 0.5j, 3j, -0.5j]), 2.0, 2)
    assert filled == 0 and np.allclose(lam, [1j, 0.5j])  # copies skipped while enough exist


@pytest.mark.regression
def test_regression_pin_neimark_sacker_frequency(ns_response):
    """docs/stability.md: NS at omega = 1.145 (this code's value 1.14522; that it is an NS
    point is checked by the monodromy multipliers above)."""
    assert round(ns_response.special("NS")[0][1].lam, 3) == 1.145
