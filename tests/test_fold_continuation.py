"""Two-parameter continuation of folds of forced responses (contband.analyses.fold)."""

import numpy as np
import pytest
from scipy.optimize import brentq

import contband as cb
from contband.analyses.fold import FoldProblem, fold_continuation
from contband.analyses.problems import ForcedResponse
from contband.continuation.branch import Point
from contband.systems._base import Excitation, LinearDerivative, Parameter, System
from contband.systems.coupled_duffing import CoupledDuffing

C, K3 = 0.1, 1.0  # x'' + c x' + x + k3 x^3 = F cos(omega t)
F_START = 0.2
CHECK_FORCES = (0.1, 0.15, 0.3)  # independent of the start at F_START
BOUNDS = (0.02, 0.35)


def duffing(force):
    return cb.Duffing(c=C, k3=K3, force=force)


@pytest.fixture(scope="module")
def curve_h5():
    start = cb.forced_response(duffing(F_START), (0.5, 2.5), harmonics=5)
    # the fold curve at the start's fixed H = 5: compared exactly with H = 5 responses
    return start, fold_continuation(start, "force", BOUNDS, report_at=CHECK_FORCES,
                                    harmonics=None)


@pytest.fixture(scope="module")
def curve_h1():
    start = cb.forced_response(duffing(F_START), (0.5, 2.5), harmonics=1)
    return fold_continuation(start, "force", BOUNDS, report_at=(0.1, 0.3), harmonics=1)


def uz_at(curve, force):
    """The points of the fold curve located exactly at ``force``, by frequency."""
    pts = [p for _, p in curve.special("UZ") if abs(p.lam - force) <= 1e-12 * force]
    return sorted(pts, key=lambda p: p.u[-1])


# -- one-term HB of the Duffing oscillator, independent of contband --------------------
# x = a cos + b sin, z = a^2 + b^2: z [(1 - w^2 + kappa z)^2 + (c w)^2] = F^2, kappa = 3 k3/4.
KAPPA = 0.75 * K3


def cusp_h1():
    """(F, omega, amplitude) of the cusp: triple root in z of the amplitude equation.

    f'' = 0 gives z = -2d/(3 kappa) with d = 1 - w^2; then f' = 0 gives d^2 = 3 c^2 w^2,
    so w^2 - sqrt(3) c w - 1 = 0 and F^2 = z (d^2 / 9 + c^2 w^2) = 32 sqrt(3) c^3 w^3 / (27 k3).
    """
    w = 0.5 * (np.sqrt(3.0) * C + np.sqrt(3.0 * C**2 + 4.0))
    z = 2.0 * np.sqrt(3.0) * C * w / (3.0 * KAPPA)
    return np.sqrt(32.0 * np.sqrt(3.0) * C**3 * w**3 / (27.0 * K3)), w, np.sqrt(z)


def folds_h1(force):
    """Fold frequencies of the one-term response: f(z) = f'(z) = 0, by brentq."""
    def f_at(w, sign):
        d = 1.0 - w * w
        z = (-2.0 * d + sign * np.sqrt(d * d - 3.0 * (C * w) ** 2)) / (3.0 * KAPPA)
        return z * ((d + KAPPA * z) ** 2 + (C * w) ** 2) - force**2

    w_min = cusp_h1()[1]  # d^2 >= 3 c^2 w^2 with d < 0 holds for w >= the cusp frequency
    grid = np.linspace(w_min * (1 + 1e-12), 3.0, 4001)
    roots = []
    for sign in (-1.0, 1.0):
        vals = np.array([f_at(w, sign) for w in grid])
        for i in np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:])):
            roots.append(brentq(f_at, grid[i], grid[i + 1], args=(sign,), xtol=1e-15,
                                rtol=1e-15))
    return sorted(roots)


# -- 1. the curve passes through the folds of independent forced responses -------------
def test_fold_curve_passes_through_the_folds_of_independent_responses(curve_h5):
    _, curve = curve_h5
    assert curve.success, curve.message
    for force in CHECK_FORCES:
        resp = cb.forced_response(duffing(force), (0.5, 2.5), harmonics=5)
        lps = sorted((p for _, p in resp.special("LP")), key=lambda p: p.lam)
        uz = uz_at(curve, force)
        assert len(lps) == len(uz) == 2
        for p_lp, p_uz in zip(lps, uz):
            # measured 3.3e-16: both locate the same singular point exactly
            assert abs(p_uz.u[-1] / p_lp.lam - 1.0) <= 5e-14
            # amplitude from the same peak helper as the tracer: comparable values; at a
            # fold the amplitude is first-order sensitive to where along the response the
            # LP was located (measured 1.8e-10)
            assert abs(p_uz.data["amplitude"] / p_lp.data["amplitude"] - 1.0) <= 2e-8
            assert p_uz.data["force"] == p_uz.lam


def test_fold_curve_of_an_asymmetric_oscillator():
    # with k2 != 0 the static harmonic takes part (a0 != 0), so the whole Jacobian does;
    # the curve still passes exactly through the folds of an independent response
    # (measured 0 relative)
    def sysm(force):
        return cb.Duffing(c=C, k2=0.3, k3=K3, force=force)

    start = cb.forced_response(sysm(F_START), (0.5, 2.5), harmonics=5)
    assert abs(start.points[0].data["_x"][0, 0]) > 1e-3
    curve = fold_continuation(start, "force", (0.05, 0.3), report_at=(0.15,), harmonics=5)
    resp = cb.forced_response(sysm(0.15), (0.5, 2.5), harmonics=5)
    lps = sorted(p.lam for _, p in resp.special("LP"))
    uz = [p.u[-1] for p in uz_at(curve, 0.15)]
    assert len(lps) == len(uz) == 2
    assert np.abs(np.array(uz) / np.array(lps) - 1).max() <= 5e-14
    # the fold frequency is second order in a location error along the response, so check
    # what g = 0 claims directly: the true HB Jacobian is singular there (measured
    # sigma_min / sigma_max <= 3.9e-17; a relative error of 1e-6 in the static entry of the
    # Jacobian the fold problem uses fails this, and only this, test)
    hb = start.context["holder"]["problem"].hb.with_system(sysm(0.15))
    for p in uz_at(curve, 0.15):
        s = np.linalg.svd(hb.evaluate(p.u[:-1], p.u[-1], jacobian=True).jac_x,
                          compute_uv=False)
        assert s[-1] / s[0] < 2e-15


# -- 2. the cusp against the closed form of the one-term balance -----------------------
def test_cusp_at_one_harmonic_matches_the_closed_form_and_is_passed(curve_h1):
    curve = curve_h1
    assert curve.success, curve.message
    f_cp, w_cp, a_cp = cusp_h1()
    cps = curve.special("CP")
    assert len(cps) == 1 and not curve.special("LP")
    i_cp, cp = cps[0]
    # measured 0, 0 and 3.8e-11 (the amplitude is a square root at the cusp)
    assert abs(cp.lam / f_cp - 1.0) <= 2e-14
    assert abs(cp.u[-1] / w_cp - 1.0) <= 2e-14
    assert abs(cp.data["amplitude"] / a_cp - 1.0) <= 4e-9
    assert cp.data["location_converged"] == 1.0
    # the smallest force on the curve is the cusp: below it the response is single-valued
    assert curve.lam.min() == cp.lam
    # passed: the fold pairs at F = 0.1 and 0.3 lie on both sides of the cusp, at the
    # frequencies of the independent one-term solution
    for force in (0.1, 0.3):
        idx = sorted(i for i, p in curve.special("UZ") if abs(p.lam - force) <= 1e-12)
        assert len(idx) == 2 and idx[0] < i_cp < idx[1]
        w_curve = sorted(curve.points[i].u[-1] for i in idx)
        # measured 2.2e-16
        assert np.max(np.abs(np.array(w_curve) / np.array(folds_h1(force)) - 1.0)) <= 2e-14


# -- 3. points of the curve are folds of the one-parameter response ---------------------
def test_points_on_the_curve_are_folds(curve_h5):
    start, curve = curve_h5
    hb5 = start.context["holder"]["problem"].hb
    resp = start.context["holder"]["problem"]
    for p in uz_at(curve, 0.15):
        hb = hb5.with_system(duffing(0.15))
        x, omega = p.u[:-1], p.u[-1]
        ev = hb.evaluate(x, omega, jacobian=True)
        assert np.linalg.norm(ev.residual) <= 4e-14  # measured 3.9e-16
        s = np.linalg.svd(ev.jac_x, compute_uv=False)
        assert s[-1] / s[0] < 2e-15  # measured 1.9e-17
        # tangent of R(x; omega) = 0 in the forced response's weighted norm
        weights = ForcedResponse(hb, resp.x_ref, resp.omega_ref).scale(x)
        a = np.column_stack([ev.jac_x, ev.dr_domega]) / weights
        t = np.linalg.svd(a)[2][-1]
        assert abs(t[-1]) < 1e-13  # measured 6.5e-16


# -- 4. the augmented Jacobian against finite differences of the residual --------------
class Saturating(System):
    """x'' + c x' + x + a tanh(x)^3 + d x^2 x' = F cos(omega t): not a polynomial.

    For cubic forces J_x is quadratic in x and the central difference along v is exact up
    to rounding; here it is not, so this case also checks the difference step.
    """

    name = "saturating"
    parameters = (Parameter("c", 0.1), Parameter("a", 1.0), Parameter("d", 0.2),
                  Parameter("force", 0.3))
    continuable = ("a", "force")
    nonlinearity_degree = 7

    n_dof = 1

    def mass(self):
        return np.eye(1)

    def damping(self):
        return np.array([[self.p["c"]]])

    def stiffness(self):
        return np.eye(1)

    def nonlinear_force(self, q, qd):
        return self.p["a"] * np.tanh(q) ** 3 + self.p["d"] * q**2 * qd

    def nonlinear_tangent(self, q, qd):
        t = np.tanh(q)
        return (3 * self.p["a"] * t**2 * (1 - t**2) + 2 * self.p["d"] * q * qd,
                self.p["d"] * q**2)

    def excitation(self):
        return (Excitation(1, np.array([self.p["force"]])),)

    def linear_derivative(self, name):
        if name == "force":
            return LinearDerivative(dexcitation=(Excitation(1, np.array([1.0])),))
        return LinearDerivative()

    def nonlinear_force_derivative(self, name, q, qd):
        return np.tanh(q) ** 3 if name == "a" else None


def fd_errors(prob, u, lam):
    """Relative errors of the whole augmented Jacobian and of its last (fold) row."""
    j_u, j_lam = prob.jacobian(u, lam)
    jac = np.column_stack([j_u, j_lam])
    fd = np.empty_like(jac)
    z = np.append(u, lam)
    for k in range(z.size):
        dz = np.zeros(z.size)
        dz[k] = 1e-5 * max(abs(z[k]), 1e-2)
        zp, zm = z + dz, z - dz
        fd[:, k] = (prob.residual(zp[:-1], zp[-1]) - prob.residual(zm[:-1], zm[-1])) / (2 * dz[k])
    return (np.linalg.norm(fd - jac) / np.linalg.norm(jac),
            np.linalg.norm(fd[-1] - jac[-1]) / np.linalg.norm(jac[-1]))


@pytest.mark.parametrize("parameter", ["force", "c", "k3"])
def test_augmented_jacobian_matches_finite_differences(curve_h5, parameter):
    start, curve = curve_h5
    hb = start.context["holder"]["problem"].hb.with_system(duffing(0.15))
    point = uz_at(curve, 0.15)[1]
    lam = duffing(0.15).p[parameter]
    rng = np.random.default_rng(3)
    for shift in (0.0, 1e-2):  # on the fold curve and off it (g != 0)
        u = point.u * (1.0 + shift * rng.normal(size=point.u.size))
        prob = FoldProblem(hb, parameter, np.ones(hb.size), point.tangent[:-2], 1.0, 1.0, 1.0)
        prob.refresh(u, lam)
        err_all, err_g = fd_errors(prob, u, lam)
        # measured 7.1e-11 and 1.0e-9 (the difference step of fd_errors, 1e-5 relative)
        assert err_all <= 1e-8 and err_g <= 1e-7, (err_all, err_g)


@pytest.mark.parametrize("parameter", ["a", "force"])
def test_augmented_jacobian_of_a_non_polynomial_force(parameter):
    sysm = Saturating()
    hb = cb.HarmonicBalance(sysm, 5)
    rng = np.random.default_rng(5)
    x = 0.5 * rng.normal(size=hb.size) / np.arange(1, hb.size + 1)
    u = np.append(x, 1.3)
    prob = FoldProblem(hb, parameter, rng.normal(size=hb.size), rng.normal(size=hb.size),
                       0.5, 1.0, 1.0)
    prob.refresh(u, sysm.p[parameter])
    err_all, err_g = fd_errors(prob, u, sysm.p[parameter])
    assert err_all <= 1e-8 and err_g <= 1e-7, (err_all, err_g)  # measured 4.3e-11, 4.1e-10


# -- starts, archive, other parameters -----------------------------------------------------
def test_start_from_a_point_with_more_harmonics(curve_h5):
    start, _ = curve_h5
    lp = start.special("LP")[0][1]
    one = fold_continuation(lp, "force", (F_START, 0.25), system=duffing(F_START),
                            harmonics=7, bothside=False, report_at=(0.22,))
    assert one.success and one.settings["harmonics"] == 7
    (p,) = uz_at(one, 0.22)
    resp = cb.forced_response(duffing(0.22), (0.5, 2.5), harmonics=7)
    assert abs(p.u[-1] / resp.special("LP")[0][1].lam - 1.0) <= 2e-14  # measured 2.2e-16


def test_fold_curve_is_archived_like_other_branches(curve_h5, tmp_path):
    _, curve = curve_h5
    cb.write(tmp_path / "fold.h5", curve)
    table = cb.load(tmp_path / "fold.h5")[curve.name]
    assert np.array_equal(table["force"], curve.lam)
    assert np.array_equal(table["frequency"], curve.column("frequency"))
    assert table.labels.count("CP") == 1 and table.settings["analysis"] == "fold"
    assert table.coefficients.shape == (len(curve), 11, 1)


# -- 5. misuse ------------------------------------------------------------------------------
def test_bad_input_is_a_clear_value_error(curve_h5):
    start, _ = curve_h5
    with pytest.raises(ValueError, match="unknown parameter 'omega'.*valid names: mass, c"):
        fold_continuation(start, "omega", BOUNDS)
    with pytest.raises(ValueError, match="'mass'.*continuable: c, k, k3, kc, force"):
        sysm = CoupledDuffing(force=0.1)
        fold_continuation(Point(np.zeros(2 * 7), 1.0, np.zeros(15)), "mass", (0.5, 2.0),
                          system=sysm)
    with pytest.raises(ValueError, match="no point LP3.*2 point.*labels on the branch: AM, EP, LP"):
        fold_continuation(start, "force", BOUNDS, at="LP3")
    with pytest.raises(ValueError, match="bounds of force must contain.*force = 0.2; got 0.3:0.4"):
        fold_continuation(start, "force", (0.3, 0.4))
    with pytest.raises(ValueError, match="force must be two different finite numbers"):
        fold_continuation(start, "force", (0.2, 0.2))
    with pytest.raises(ValueError, match="system= is needed"):
        fold_continuation(start.points[0], "force", BOUNDS)
    bb = cb.backbone(cb.Duffing(), (0.1, 0.5), harmonics=3)
    with pytest.raises(ValueError, match="starts from a forced response.*Backbone"):
        fold_continuation(bb, "force", BOUNDS, at=0)


def test_fold_gradient_difference_step_is_second_order(monkeypatch):
    """docs/stability.md: for a tanh^3 force the g row is off by 2e-7 and 2e-9 at relative
    steps 1e-3 and 1e-4 (O(h^2)), so about 1e-11 at the default eps^(1/3) = 6e-6."""
    import contband.analyses.fold as fold

    sysm = Saturating()
    hb = cb.HarmonicBalance(sysm, 5)
    rng = np.random.default_rng(5)
    x = 0.5 * rng.normal(size=hb.size) / np.arange(1, hb.size + 1)
    u = np.append(x, 1.3)
    borders = rng.normal(size=hb.size), rng.normal(size=hb.size)
    errs = []
    for step in (1e-3, 1e-4):
        monkeypatch.setattr(fold, "FD_RELATIVE_STEP", step)
        prob = FoldProblem(hb, "a", *borders, 0.5, 1.0, 1.0)
        prob.refresh(u, sysm.p["a"])
        errs.append(fd_errors(prob, u, sysm.p["a"])[1])
    # measured 2.25e-7 and 2.27e-9
    assert f"{errs[0]:.0e} {errs[1]:.0e}" == "2e-07 2e-09"
    assert 90 < errs[0] / errs[1] < 110
