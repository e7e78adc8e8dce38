"""Every Jacobian against central finite differences, H in {1, 4, 32}.

The differences are Richardson-extrapolated central differences, ``(4 D(h) - D(2h)) / 3``:
exact for polynomials of degree <= 4 up to rounding, and the residuals of the cubic
models are cubic in the state and quadratic in omega and the velocity. They resolve the
Jacobians to about 1e-13 (measured values beside each check), so that a relative error
of 1e-6 in any term fails the test by orders of magnitude.
"""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband.analyses.problems import Backbone, ForcedParameter, ForcedResponse, FreeParameter


def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


def _state(hb, rng, size):
    h = hb.n_harmonics
    decay = np.concatenate([[1.0], np.repeat(1.0 / np.arange(1, h + 1) ** 2, 2)])
    return (rng.normal(size=(2 * h + 1, hb.n_dof)) * decay[:, None] * size).ravel()


def _central(f, x, eps):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.column_stack(cols)


def _fd(f, x, eps):
    """Richardson-extrapolated central differences (error O(eps^4), none for cubics)."""
    return (4.0 * _central(f, x, eps) - _central(f, x, 2.0 * eps)) / 3.0


def _fd1(g, v, eps):
    """The same for a scalar argument ``v``."""
    def d(h):
        return (g(v + h) - g(v - h)) / (2.0 * h)
    return (4.0 * d(eps) - d(2.0 * eps)) / 3.0


MODELS = {
    "duffing": (cb.Duffing(c=0.3, k3=2.0, force=0.5), 0.5, "k3", 1.3),
    "string": (cb.VacuumString(velocity=0.6, n_elements=6, damping=0.01, force=1.0),
               0.02, "velocity", 90.0),
    # a diagonal tangent under a coupled stiffness: the sparse pattern is not the nonlinear
    # one (H = 1: mostly linear entries; H = 4, 32: mostly nonlinear), the two other
    # branches of the sparse fast path
    "coupled": (cb.CoupledDuffing(c=0.2, k3=1.5, kc=0.3, force=0.4), 0.5, "kc", 1.2),
}


@pytest.mark.parametrize("h", [1, 4, 32])
@pytest.mark.parametrize("model", list(MODELS))
@pytest.mark.parametrize("sparse", [False, True])
def test_hb_jacobians(model, h, sparse):
    sysm, size, pname, omega = MODELS[model]
    rng = np.random.default_rng(h)
    hb = cb.HarmonicBalance(sysm, h, sparse=sparse)
    if sparse and model == "coupled":  # the branch this model is here for
        plan = hb._sparse_plan()
        assert not plan["nl_covers"]
        assert (2 * plan["lin"].size > plan["pattern"].size) == (h == 1)
    x = _state(hb, rng, size)
    xi = 0.07
    ev = hb.evaluate(x, omega, xi, jacobian=True, parameter=pname)
    jac = _dense(ev.jac_x)
    jfd = _fd(lambda v: hb.evaluate(v, omega, xi).residual, x, 1e-2 * size)
    # measured <= 3.9e-14 (string), 9.1e-15 (Duffing), 9.5e-15 (coupled)
    assert np.abs(jac - jfd).max() <= 4e-12 * np.abs(jac).max()
    # R is quadratic in omega and linear in xi and in k3 / quadratic in the velocity:
    # large steps are exact and keep the rounding small (measured <= 4.9e-11, 3.2e-10 and
    # 1.5e-11 for the string, whose residual is dominated by K x)
    dw = _fd1(lambda w: hb.evaluate(x, w, xi).residual, omega, 1e-2 * omega)
    assert np.abs(dw - ev.dr_domega).max() <= 5e-9 * np.abs(dw).max()
    dxi = _fd1(lambda z: hb.evaluate(x, omega, z).residual, xi, 1.0)
    assert np.abs(dxi - ev.dr_dxi).max() <= 3e-8 * np.abs(dxi).max()
    p0 = sysm.p[pname]
    dpar = _fd1(lambda p: cb.HarmonicBalance(sysm.with_params(**{pname: p}), h)
                .evaluate(x, omega, xi).residual, p0, 1e-2 * max(abs(p0), 1.0))
    assert np.abs(dpar - ev.dr_dparam).max() <= 2e-9 * np.abs(dpar).max()


@pytest.mark.parametrize("name", ["velocity", "tension", "force", "damping", "youngs_modulus"])
def test_hb_parameter_derivative_every_string_parameter(name):
    sysm = cb.VacuumString(velocity=0.6, n_elements=6, damping=0.01, force=1.0)
    hb = cb.HarmonicBalance(sysm, 4)
    x = _state(hb, np.random.default_rng(1), 0.02)
    ev = hb.evaluate(x, 90.0, 0.0, parameter=name)
    p0 = sysm.p[name]

    def deriv(dp):
        return _fd1(lambda p: cb.HarmonicBalance(sysm.with_params(**{name: p}), 4)
                    .evaluate(x, 90.0).residual, p0, dp)

    # best of several steps: truncation error falls and rounding error grows as dp shrinks
    # (measured <= 1.7e-10; damping 1.2e-9, rounding-limited: its term is 1e-8 of K x)
    err = min(np.abs(deriv(f * abs(p0)) - ev.dr_dparam).max() / np.abs(ev.dr_dparam).max()
              for f in (1e-1, 1e-2, 1e-3, 1e-4))
    assert err <= (2e-7 if name == "damping" else 2e-8)


def _check_problem(problem, u, lam):
    j_u, j_lam = problem.jacobian(u, lam)
    j_u = _dense(j_u)
    # best of several steps: truncation error falls and rounding error grows as the step shrinks
    # (measured: J_u <= 1.6e-14, J_lambda <= 2.5e-11 of their largest entries)
    err_u = min(np.abs(j_u - _fd(lambda v: problem.residual(v, lam), u, f * np.abs(u).max())).max()
                for f in (1e-2, 1e-3, 1e-4))
    assert err_u <= 2e-12 * np.abs(j_u).max()
    err_l = min(np.abs(_fd1(lambda v: problem.residual(u, v), lam, f * max(abs(lam), 1.0))
                       - j_lam).max() for f in (1e-2, 1e-3, 1e-4))
    assert err_l <= 3e-9 * np.abs(j_lam).max()


@pytest.mark.parametrize("h", [1, 4])
def test_problem_jacobians(h):
    rng = np.random.default_rng(7)
    sysm, size, _, omega = MODELS["string"]
    hb = cb.HarmonicBalance(sysm, h)
    x = _state(hb, rng, size)
    _check_problem(ForcedResponse(hb, size, omega), x, omega)
    _check_problem(ForcedParameter(hb, "velocity", omega, size, 1.0), x, 0.6)
    free = cb.HarmonicBalance(sysm.with_params(force=0.0, damping=0.0), h)
    u = np.concatenate([x / size, [omega, 0.01]])
    _check_problem(Backbone(free, sysm.amplitude_dof(), omega), u, np.log(size))
    _check_problem(FreeParameter(free, "velocity", size, sysm.amplitude_dof(), omega, 1.0),
                   u, 0.6)


def test_parameter_derivative_includes_the_epmc_term():
    """d/dp of -xi M q' when the parameter changes the mass (here the Duffing mass)."""
    sysm = cb.Duffing(c=0.2, k3=1.5, mass=1.3)
    hb = cb.HarmonicBalance(sysm, 4)
    x = _state(hb, np.random.default_rng(5), 0.5)
    xi = 0.15
    ev = hb.evaluate(x, 1.1, xi, parameter="mass")

    def deriv(dp):
        r = [cb.HarmonicBalance(sysm.with_params(mass=1.3 + s * dp), 4).evaluate(x, 1.1, xi)
             .residual for s in (1, -1)]
        return (r[0] - r[1]) / (2 * dp)

    err = min(np.abs(deriv(f) - ev.dr_dparam).max() for f in (1e-3, 1e-5))
    assert err <= 2e-11 * np.abs(ev.dr_dparam).max()  # measured 1.8e-13


# -- the AFT sample count -----------------------------------------------------------------

class Quintic(cb.Duffing):
    """x'' + x + k3 x^5: degree 5 (aliasing needs 6H + 1 samples)."""

    nonlinearity_degree = 5

    def nonlinear_force(self, q, qd):
        return self.p["k3"] * q**5

    def nonlinear_tangent(self, q, qd):
        return 5.0 * self.p["k3"] * q**4, None


@pytest.mark.parametrize("sysm", [cb.Duffing(k3=1.5, c=0.1), Quintic(k3=1.5, c=0.1)],
                         ids=["cubic", "quintic"])
def test_user_n_time_is_alias_free_and_keeps_epsilon2(sysm):
    h, p = 4, sysm.nonlinearity_degree
    n_min = (p + 1) * h + 1
    assert cb.HarmonicBalance.minimum_n_time(sysm, h) == n_min
    with pytest.raises(cb.ParameterError, match=f"n_time must be an integer >= .*= {n_min}"):
        cb.HarmonicBalance(sysm, h, n_time=n_min - 1)
    ref = cb.HarmonicBalance(sysm, h)
    x = _state(ref, np.random.default_rng(2), 0.8)
    r_ref = ref.evaluate(x, 1.2, jacobian=True)
    e_ref = ref.epsilon2(x, 1.2)
    for n_time in (n_min, n_min + 7):
        hb = cb.HarmonicBalance(sysm, h, n_time=n_time)
        ev = hb.evaluate(x, 1.2, jacobian=True)
        # alias-free: the same Galerkin projection (measured <= 1e-15 of the largest entry)
        assert np.abs(ev.residual - r_ref.residual).max() <= 1e-13 * np.abs(r_ref.residual).max()
        assert np.abs(ev.jac_x - r_ref.jac_x).max() <= 1e-13 * np.abs(r_ref.jac_x).max()
        # epsilon2 is sampled on its own grid: finite and the default's
        assert np.isfinite(hb.epsilon2(x, 1.2))
        assert hb.epsilon2(x, 1.2) == pytest.approx(e_ref, rel=1e-12)
    # with 4H + 1 samples the quintic aliases its retained harmonics: refused
    if p == 5:
        with pytest.raises(cb.ParameterError, match="alias"):
            cb.HarmonicBalance(sysm, h, n_time=4 * h + 1)


def test_resize_keeps_a_given_sample_count_per_harmonic():
    s = cb.Duffing()
    assert cb.HarmonicBalance(s, 4).resize(8).n_time == cb.HarmonicBalance(s, 8).n_time
    hb = cb.HarmonicBalance(s, 4, n_time=40)
    assert hb.n_time_given and hb.resize(8).n_time == 80 and hb.resize(2).n_time == 20
    assert hb.resize(8).resize(4).n_time == 40
    assert cb.HarmonicBalance(s, 4, n_time=17).resize(1).n_time == 5  # at least 4H + 1


def test_discretizations_of_one_layout_share_the_jacobian_tables_and_give_the_same_bits():
    """A parameter continuation builds one discretization per parameter value: the
    product-to-sum tables (H, DOFs and tangent pattern only) are built once per run and
    shared read-only; the Jacobian is bit for bit that of tables built afresh."""
    from contband._core import scope

    s = cb.VacuumString(velocity=0.5, n_elements=6)
    x = _state(cb.HarmonicBalance(s, 5), np.random.default_rng(3), 0.01)
    with scope.run(fresh=True):
        a = cb.HarmonicBalance(s, 5)
        b = a.with_system(s.with_params(velocity=0.6))
        assert b._gc1 is a._gc1 and b._flat is a._flat and not a._gc1.flags.writeable
        assert cb.HarmonicBalance(s, 6)._gc1.shape != a._gc1.shape  # keyed by H
        jac = _dense(b.evaluate(x, 1.3, jacobian=True).jac_x)
    with scope.run(fresh=True):
        fresh = cb.HarmonicBalance(s.with_params(velocity=0.6), 5)
        assert fresh._gc1 is not a._gc1
        np.testing.assert_array_equal(_dense(fresh.evaluate(x, 1.3, jacobian=True).jac_x), jac)
