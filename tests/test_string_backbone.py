"""Vacuum string: HB backbones against closed-form limits and time integration."""

import numpy as np
import pytest

import contband as cb
from contband.references import kirchhoff_carrier_frequency, moving_string_frequencies


# above V = 1 the FE mesh has spurious grid-scale flutter modes (reported as a warning by
# linear_modes); the physical fundamental is unaffected and converges at O(h^2)
@pytest.mark.filterwarnings("ignore:.* real \\(divergence\\) and .* complex \\(flutter\\) "
                            "non-imaginary eigenvalues:"
                            "contband.systems.linear.ComplexFrequencyWarning")
@pytest.mark.parametrize("velocity", [0.0, 0.5, 0.9, 1.2, 1.5])
def test_linear_limit_of_hb_backbone(velocity):
    """Small-amplitude HB backbone = FE eigenfrequency -> |1 - V^2| at O(h^2)."""
    errs, hs = [], []
    for n_el in (12, 24, 48):
        s = cb.VacuumString(velocity=velocity, n_elements=n_el)
        b = cb.backbone(s, (1e-7, 1.2e-7), harmonics=1)
        assert b.success, b.message
        f_fe = cb.linear_modes(s, 1).omega[0] / s.omega_l0
        # HB at A/L = 1e-7 is the linear FE mode to solver precision (cubic terms ~ 1e-11)
        assert b.points[0].data["F"] == pytest.approx(f_fe, rel=1e-8)
        errs.append(abs(b.points[0].data["F"] - moving_string_frequencies(1, velocity)))
        hs.append(s.p["length"] / n_el)
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.8 < rate < 2.3, rate
    # 48 elements: within 0.5 % (the 12-element error is 0.3 % at V = 0, 3.5 % at V = 1.2)
    assert errs[-1] / moving_string_frequencies(1, velocity) < 5e-3


def test_kirchhoff_carrier_backbone_at_rest():
    """V = 0: the u-w model reproduces Kirchhoff-Carrier within mesh + inertia error.

    The linear FE error (2.9e-3 at 12 elements, O(h^2)) is removed by scaling with the
    FE linear frequency, so the check is on the nonlinear part. What remains is the FE
    error of the nonlinear shift (O(h^2): -5.0e-3, -9.2e-4 of the shift at 12, 24
    elements) and the longitudinal inertia that Kirchhoff-Carrier neglects (EA/T0 =
    1355, longitudinal modes 37 times higher: +2e-4 to +3.4e-4 of the shift at 96
    elements, where the FE part is small).
    """
    shift_err = {}
    for n_el in (12, 24, 48):
        s = cb.VacuumString(velocity=0.0, n_elements=n_el)
        b = cb.backbone(s, (0.0, 0.01), harmonics="auto")
        assert b.success, b.message
        A, F = b.column("amplitude"), b.column("F")
        assert A[-1] == pytest.approx(0.01, rel=1e-9)
        ref = kirchhoff_carrier_frequency(A, s.axial_stiffness / s.p["tension"])
        f_fe = cb.linear_modes(s, 1).omega[0] / s.omega_l0
        shift_err[n_el] = (F[-1] / f_fe - 1) / (ref[-1] - 1) - 1
        if n_el == 48:
            # measured: |F / F_fe / F_KC - 1| <= 9.1e-6 (48 el.), 3.6e-5 (96 el.: the
            # inertia floor); 1e-4 is 1e-3 of the nonlinear shift (0.117)
            assert np.abs(F / f_fe / ref - 1).max() <= 1e-4
            assert abs(shift_err[48]) <= 1e-3  # measured 8.6e-5
    # the FE error of the shift converges at O(h^2) (ratio 5.4 measured)
    assert shift_err[12] < shift_err[24] < 0
    assert abs(shift_err[12] / shift_err[24]) > 3.5
    # paper data (h = 0.49 mm): F = 1.11741 at A/L = 0.01 (exact Kirchhoff-Carrier)
    assert ref[-1] == pytest.approx(1.11741, abs=1e-5)


def _newton_at(prob, u, lam):
    """Newton on ``prob`` at fixed parameter ``lam`` (dense, small problems)."""
    for _ in range(30):
        j = prob.jacobian(u, lam)[0]
        du = np.linalg.solve(j.toarray() if hasattr(j, "toarray") else j,
                             -prob.residual(u, lam))
        u = u + du
        if np.abs(du).max() <= 1e-13 * np.abs(u).max():
            return u
    raise AssertionError("Newton did not converge")


def test_backbone_through_harmonic_changes_is_continuous_and_conservative():
    s = cb.VacuumString(velocity=0.5)
    b = cb.backbone(s, (0.0, 0.01), harmonics="auto", eps2=1e-4)
    assert b.success, b.message
    h = b.column("harmonics")
    changes = np.flatnonzero(np.diff(h) != 0)
    assert changes.size >= 1 and h.max() > 4
    problems = {p.n_harmonics: p for p in b.context["holder"]["by_size"].values()}
    for i in changes:
        # the first point after a change is the point that triggered it, re-converged
        # with more harmonics at the same parameter: it must be the solution of the new
        # H there (measured |dF|/F = 6.8e-16), and the old H's solution at the same
        # parameter must differ from it by less than the old H's error estimate
        # (measured 4.4e-5 with eps2 = 1.9e-3 at H = 4 -> 9), while H = 16 agrees
        # with the new H to its estimate (measured 6.9e-8, eps2 = 3.9e-7)
        p = b.points[i + 1]
        new = problems[h[i + 1]]
        f = {}
        eps = {}
        for hh in (h[i], h[i + 1], 16):
            prob = new.resized(hh)
            u = _newton_at(prob, new.convert(p.u, prob), p.lam)
            x, omega, xi = prob.state(u, p.lam)
            f[hh], eps[hh] = omega / s.omega_l0, prob.hb.epsilon2(x, omega, xi)
        assert abs(f[h[i + 1]] / p.data["F"] - 1) <= 1e-13
        assert eps[h[i]] > 1e-4 >= p.data["epsilon2"]  # why H was raised
        assert 1e-7 < abs(f[h[i]] / p.data["F"] - 1) <= eps[h[i]]
        assert abs(f[16] / p.data["F"] - 1) <= eps[h[i + 1]]
    assert np.all(np.diff(b.column("s")[1:]) >= 0)
    # the unfolding (EPMC) parameter of a conservative system stays ~0
    assert np.max(np.abs(b.column("xi")) / b.column("frequency")) < 1e-9
    assert np.max(b.column("epsilon2")) <= 1e-4


def test_string_hb_solution_is_periodic_under_time_integration():
    from scipy.integrate import solve_ivp

    s = cb.VacuumString(velocity=0.5, n_elements=8)
    b = cb.backbone(s, (0.0, 0.005), harmonics=12)
    p = b.points[-1]
    H = 12
    hb = cb.HarmonicBalance(s, H)
    psi, omega = p.u[:-2], p.u[-2]
    X = np.exp(p.lam) * hb.coefficients(psi)
    from contband.discretizations.harmonic_balance import synthesize
    M, C, K = s.mass(), s.damping(), s.stiffness()
    Minv = np.linalg.inv(M)
    n = s.n_dof

    def rhs(t, y):
        q, v = y[:n], y[n:]
        f = s.nonlinear_force(q[None], v[None])[0]
        return np.concatenate([v, -Minv @ (C @ v + K @ q + f)])

    y0 = np.concatenate([synthesize(X, 0.0), omega * synthesize(X, 0.0, 1)])
    T = 2 * np.pi / omega
    sol = solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=[T / 3, T])
    ref = synthesize(X, omega * np.array([T / 3, T]))
    scale = np.abs(X).max()
    assert np.abs(sol.y[:n].T - ref).max() < 1e-5 * scale
