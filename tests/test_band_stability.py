"""Stability of the air-coupled band: Hill's method on the modal fluid state model.

The condensed fluid operator of the ``decomposed``/``modal`` band depends on the Floquet
exponent, so Hill's method runs on :class:`ModalStateBand` (string DOFs + fluid modal
coordinates). Checked here, on the coarse test mesh (``mesh_level=0``, 6 elements):

1. its HB solution restricted to the string is the ``modal`` band's, and the lifted
   fluid coordinates are its own;
2. stability along forced responses and backbones traced with ``stability=True``;
3. Hill's multipliers against the monodromy matrix of the variational equations,
   integrated in time independently of the HB code;
4. for ``decomposed``, convergence of the exponents with the number of fluid modes,
   against the exact exponents of the nonlinear eigenproblem with the condensed
   operator evaluated at complex frequencies.
"""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import solve_ivp
from scipy.optimize import linear_sum_assignment
from threadpoolctl import threadpool_limits

import contband as cb
from contband.analyses.response import linear_guess
from contband.analyses.stability import band_floquet, floquet, state_model, to_state_model
from contband.systems.fluid.band import BandInAir
from contband.systems.fluid.modal_state import ModalStateBand

COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5)


@pytest.fixture(autouse=True)
def _one_blas_thread():
    with threadpool_limits(1):  # the dense eigenproblems are faster without oversubscription
        yield


def _solve(hb, omega, tol=1e-14):
    """Newton on the HB equations at fixed frequency from the linear response."""
    x = linear_guess(hb, omega)
    for _ in range(40):
        ev = hb.evaluate(x, omega, jacobian=True)
        if sp.issparse(ev.jac_x):
            dx = spla.spsolve(ev.jac_x.tocsc(), -ev.residual)
        else:
            dx = np.linalg.solve(ev.jac_x, -ev.residual)
        x = x + dx
        if np.abs(dx).max() <= tol * np.abs(x).max():
            return x
    raise AssertionError("Newton did not converge")


def _match(a, b):
    """Distances of an optimal one-to-one matching of two multiplier sets (a's order)."""
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(d)
    out = np.empty(len(a))
    out[r] = d[r, c]
    return out


# -- 1. the state model reproduces the modal formulation ----------------------------------

@pytest.mark.parametrize("kw", [dict(radiation="all"), dict(radiation="none"),
                                dict(radiation="all", modal_damping="diagonal"),
                                dict(radiation="all", half_model="yes")])
def test_state_model_hb_solution_equals_modal_formulation(kw):
    band = BandInAir(formulation="modal", n_modes=20, force=0.5, damping=0.01, **COARSE, **kw)
    st = ModalStateBand.from_band(band)
    assert st.n_modes == 20 and st.n_dof == band.n_dof + 20
    omega, H = 0.25 * band.omega_l0, 4
    # the condensed state model is the band's operator Z_k, harmonic by harmonic
    m, c, k = st.mass(), st.damping(), st.stiffness()
    ns = st.n_string
    for j in range(1, H + 1):
        s = j * omega
        dyn = k - s * s * m + 1j * s * c
        z = dyn[:ns, :ns] - dyn[:ns, ns:] @ np.linalg.solve(dyn[ns:, ns:], dyn[ns:, :ns])
        s0 = band.string
        z -= s0.stiffness() - s * s * s0.mass() + 1j * s * s0.damping()
        zb = band.harmonic_operator(j, omega)[0]
        assert np.abs(z - zb).max() <= 3e-13 * np.abs(zb).max()  # measured 2.7e-15
    hb_band, hb_st = cb.HarmonicBalance(band, H), cb.HarmonicBalance(st, H)
    X_band = hb_band.coefficients(_solve(hb_band, omega))
    X_st = hb_st.coefficients(_solve(hb_st, omega))
    assert np.abs(X_band).max() / band.p["length"] > 2e-3  # nonlinear: A/L = 0.0024 to 0.008
    err_q = np.abs(st.restrict(X_st) - X_band).max() / np.abs(X_band).max()
    assert err_q <= 1e-13  # measured <= 8.9e-16 (four variants)
    # lifting the band's solution gives the state model's fluid coordinates ...
    lifted = st.lift(X_band, omega)
    assert np.abs(lifted - X_st).max() <= 1e-13 * np.abs(X_st).max()  # measured 8.9e-16
    # ... and a solution of its HB equations
    hb_l, x_l = to_state_model(hb_band, X_band.ravel(), omega)
    assert hb_l.system is state_model(band)  # cached per band object
    res = hb_l.evaluate(x_l, omega).residual
    # measured <= 9.1e-13
    assert np.abs(res).max() <= 1e-10 * np.abs(hb_l.external_force()).max()


def test_state_model_branches_equal_modal_band():
    # the state model is a System like any other: continuation gives the band's branch
    band = BandInAir(formulation="modal", n_modes=6, radiation="all", force=0.3,
                     damping=0.005, **COARSE)
    w0 = band.omega_l0
    rep = [0.22 * w0, 0.26 * w0, 0.30 * w0]
    amp = {}
    for name, s in (("band", band), ("state", ModalStateBand.from_band(band))):
        b = cb.forced_response(s, (0.20 * w0, 0.32 * w0), harmonics=3, report_at=rep)
        amp[name] = np.array([p.data["amplitude"] for _, p in b.special()
                              if p.label in ("UZ", "LP")])
    assert amp["band"].size == 9  # 0.26 and 0.30 are crossed three times; two folds
    assert np.abs(amp["state"] / amp["band"] - 1).max() <= 1e-8  # measured 2.4e-10


def test_state_model_parameters_and_derivatives():
    band = BandInAir(formulation="decomposed", radiation="all", force=0.1, **COARSE)
    st = ModalStateBand.from_band(band, n_modes=8)
    assert st.p["formulation"] == "modal" and st.n_modes == 8
    assert st.band._static is not None  # truncated: the static correction is in the mass
    with pytest.raises(cb.ParameterError):
        ModalStateBand(formulation="decomposed", **COARSE)
    # the air-density derivative of the state model's mass matrix is exact
    h = 1e-3
    dm = st.linear_derivative("air_density").dM
    fd = (st.with_params(air_density=1.2 + h).mass()
          - st.with_params(air_density=1.2 - h).mass()) / (2 * h)
    assert np.abs(dm - fd).max() <= 2e-11 * np.abs(dm).max()  # linear in rho: 1.7e-13
    # the HB residual derivative in a string parameter through the padded blocks
    hb = cb.HarmonicBalance(st, 2)
    x = np.random.default_rng(1).normal(size=hb.size) * np.tile(st.dof_scale(), 5) * 1e-3
    w = 0.25 * st.omega_l0
    ev = hb.evaluate(x, w, parameter="tension")
    dt = 1e-4 * st.p["tension"]
    res = [cb.HarmonicBalance(st.with_params(tension=st.p["tension"] + d), 2)
           .evaluate(x, w).residual for d in (dt, -dt)]
    fd = (res[0] - res[1]) / (2 * dt)
    # central difference, measured 2.0e-9 of the largest entry
    assert np.abs(ev.dr_dparam - fd).max() <= 2e-7 * np.abs(fd).max()


def test_hill_on_condensed_band_uses_the_state_model():
    band = BandInAir(formulation="modal", n_modes=10, radiation="all", force=0.5, damping=0.01,
                     **COARSE)
    hb = cb.HarmonicBalance(band, 4)
    omega = 0.25 * band.omega_l0
    x = _solve(hb, omega)
    fl = floquet(hb, x, omega)  # refused before: now the automatic state-model path
    assert "10 string DOFs + 10 fluid modes" in fl.model
    hb_s, x_s = to_state_model(hb, x, omega)
    direct = floquet(hb_s, x_s, omega)
    assert np.abs(fl.multipliers - direct.multipliers).max() <= 1e-12
    assert fl.multipliers.size == 2 * hb_s.n_dof and fl.stable
    assert band_floquet(hb, x, omega).n_unstable == 0


@pytest.mark.parametrize("radiation", ["none", "all"])
@pytest.mark.parametrize("H", [1, 2, pytest.param(4, marks=pytest.mark.slow)])
def test_hill_on_full_equals_all_modes_state_model(H, radiation):
    # Hill on the full formulation (pressures as states) against the all-modes modal
    # state model of the same band: the same model in other fluid coordinates. In the
    # closed box the state model's largest |mu| is 1 - 7.1e-7 (H = 2), and full used to
    # report n_unstable = 1 there (mu = 1 + 9.7e-6): its 604 neutral multipliers of the
    # pressure classes the band does not load were left to the round-off of a Hill
    # eigenproblem four times larger
    kw = dict(radiation=radiation, force=0.5, damping=0.01, **COARSE)
    full = BandInAir(formulation="full", **kw)
    omega = 0.25 * full.frequency_scale()
    hb = cb.HarmonicBalance(full, H)
    fl = floquet(hb, _solve(hb, omega), omega)
    band = BandInAir(formulation="modal", n_modes=0, **kw)  # all modes of the loaded class
    hbm = cb.HarmonicBalance(band, H)
    ref = floquet(hbm, _solve(hbm, omega), omega)
    n_loaded = full._pressure_coordinates()[1][0]
    assert f"{n_loaded} fluid modes" in ref.model and ref.multipliers.size == 2 * (10 + n_loaded)
    assert fl.multipliers.size == 2 * full.n_dof
    assert fl.n_unstable == ref.n_unstable == 0
    # every state-model multiplier is among full's: measured <= 4.0e-11 (H = 1, 2, 4)
    assert _match(ref.multipliers, fl.multipliers).max() <= 1e-9
    # the extra ones are the uncoupled pressure classes: neutral (closed box, measured
    # ||mu| - 1| <= 2.3e-16) or damped (radiation, |mu| <= 1 + 7.6e-13), never unstable
    extra = fl.uncoupled
    assert extra.size == 2 * (full.n_fluid - n_loaded)
    if radiation == "none":
        assert np.abs(np.abs(extra) - 1).max() <= 1e-13
        # the constant pressure of the closed box: a neutral double multiplier at +1
        assert np.count_nonzero(extra == 1.0) == 2
    else:
        assert np.abs(extra).max() <= 1 + 1e-10


def test_hill_on_full_conservative_backbone():
    # closed box, no damping: the full formulation's backbone point is neutral; the
    # trivial pair (phase, neighbouring orbit) is removed from the coupled DOFs, not the
    # constant-pressure pair at exactly +1 of an uncoupled class
    H = 2
    full = BandInAir(formulation="full", radiation="none", **COARSE)
    b = cb.backbone(full, (0.0, 0.006), harmonics=H,
                    step=cb.StepOptions(ds=0.3, ds_min=1e-6, ds_max=1.0))
    assert b.success
    p = b.points[-2]
    x, omega, xi = b.context["holder"]["problem"].state(p.u, p.lam)
    assert p.data["amplitude"] > 0.004 and abs(xi) < 1e-12 * omega
    hb = cb.HarmonicBalance(full, H)
    fl = floquet(hb, x, omega, xi, autonomous=True)
    assert fl.n_unstable == 0 and fl.multipliers.size == 2 * full.n_dof - 2
    # measured: ||mu| - 1| <= 2.1e-12; trivial pair 3.8e-7 from +1 along the circle (a
    # Jordan block split by the Newton tolerance), |mu_trivial| - 1 = 5e-13
    assert np.abs(np.abs(fl.multipliers) - 1).max() <= 1e-10
    assert np.abs(fl.trivial - 1).max() <= 1e-5
    assert np.count_nonzero(fl.uncoupled == 1.0) == 2  # kept: not trivial
    # the all-modes state model on the same orbit (string part lifted): measured 1.5e-11
    hbm = cb.HarmonicBalance(BandInAir(formulation="modal", n_modes=0, radiation="none",
                                       **COARSE), H)
    hb_s, x_s = to_state_model(hbm, hb.coefficients(x)[:, :full.string.n_dof].ravel(), omega)
    ref = floquet(hb_s, x_s, omega, xi, autonomous=True)
    assert _match(ref.multipliers, fl.multipliers).max() <= 1e-9


# -- 2. stability along branches traced with stability=True --------------------------------

def test_forced_response_stability_changes_at_the_folds():
    band = BandInAir(formulation="modal", n_modes=6, radiation="all", force=0.3,
                     damping=0.005, **COARSE)
    w0 = band.omega_l0
    b = cb.forced_response(band, (0.20 * w0, 0.32 * w0), harmonics=3, stability=True)
    assert b.success
    assert b.settings["stability_model"].startswith("modal state model")
    lp = [i for i, _ in b.special("LP")]
    assert len(lp) == 2  # hardening: the resonance overhangs
    st = b.column("stable")
    assert np.all(st[: lp[0]] == 1) and np.all(st[lp[1] + 1:] == 1)
    assert np.all(st[lp[0] + 1: lp[1]] == 0)  # the middle branch is unstable
    # one real multiplier through +1 at each fold
    n_unst = b.column("n_unstable")
    assert np.all(n_unst[lp[0] + 1: lp[1]] == 1)
    for i in lp:
        # measured |mu_max - 1| <= 5.6e-9
        assert b.points[i].data["max_multiplier"] == pytest.approx(1.0, abs=1e-6)
    assert not b.special("PD") and not b.special("NS")


BACKBONE_STEP = cb.StepOptions(ds=0.3, ds_min=1e-6, ds_max=1.0)


@pytest.fixture(scope="module", params=["modal", "decomposed"])
def damped_backbone(request):
    """The band with radiation and structural damping: its backbone with stability."""
    with threadpool_limits(1):
        modes = {"n_modes": 10} if request.param == "modal" else {}  # modal only
        band = BandInAir(radiation="all", damping=0.002, formulation=request.param,
                         **modes, **COARSE)
        return request.param, band, cb.backbone(band, (0.0, 0.008), harmonics=4,
                                                stability=True, step=BACKBONE_STEP)


def test_backbone_stability_in_air(damped_backbone):
    form, band, damped = damped_backbone
    step = BACKBONE_STEP
    kw = dict(formulation=form, **({"n_modes": 10} if form == "modal" else {}), **COARSE)
    # closed box, no damping: a conservative family, multipliers on the unit circle
    # the decomposed orbit is not an exact solution of the truncated state model: its
    # trivial multipliers are off +1 by up to 0.024 (measured), which is reported
    with (pytest.warns(cb.ContbandWarning, match="trivial") if form == "decomposed"
          else warnings.catch_warnings()):
        if form == "modal":
            warnings.simplefilter("error")
        cons = cb.backbone(BandInAir(radiation="none", **kw), (0.0, 0.008), harmonics=4,
                           stability=True, step=step)
    assert cons.success and np.all(cons.column("stable")[1:] == 1)
    for p in cons.points[1:]:
        fl = p.data["_floquet"]
        assert np.abs(np.abs(fl.multipliers) - 1).max() < 5e-10  # measured 5.1e-12
        # phase and neighbouring orbit: a Jordan block at +1 for the state model's own
        # solution (modal). For the decomposed solution the mode truncation splits it
        # along the circle, with square-root sensitivity (measured 4.7e-4 at A/L = 1e-5
        # to 0.0245 at 0.008 with 20 modes); on the unit circle either way
        assert np.abs(fl.trivial - 1).max() < (1e-6 if form == "modal" else 0.05)
        assert np.abs(np.abs(fl.trivial) - 1).max() < 1e-6
        assert p.data["trivial_deviation"] == np.abs(fl.trivial - 1).max()  # recorded
    # radiation (and structural) damping: the multipliers of the damped band about the
    # EPMC orbit lie inside the unit circle
    assert damped.success and np.all(damped.column("damping_ratio")[1:] > 0.05)
    assert np.all(damped.column("max_multiplier")[1:] < 1.0)
    assert np.all(damped.column("stable")[1:] == 1)
    expected = "20 fluid modes" if form == "decomposed" else "10 fluid modes"
    assert expected in damped.settings["stability_model"]
    # whereas the EPMC system's own multipliers flag every mode less damped than the
    # followed one (here the longitudinal ones, which do not radiate): exp(xi T / 2)
    p = damped.points[3]
    x, omega, xi = damped.context["holder"]["problem"].state(p.u, p.lam)
    hb = cb.HarmonicBalance(band, 4)
    with warnings.catch_warnings():
        # dissipative: only the phase multiplier is trivial, the second one removed may be
        # a physical one far from +1 (then reported: 4.7e-2 for decomposed)
        warnings.filterwarnings("ignore", "the multipliers removed as trivial are",
                                cb.ContbandWarning)
        epmc = floquet(hb, x, omega, xi, autonomous=True)
    assert epmc.n_unstable > 0
    grow = np.exp(0.5 * (xi - band.p["damping"] / band.p["mass_per_length"]) * 2 * np.pi / omega)
    assert np.abs(epmc.multipliers).max() == pytest.approx(grow, rel=1e-3)  # 1.1e-4


@pytest.mark.regression
def test_regression_pin_damping_ratios_in_air(damped_backbone):
    """docs/stability.md: 10 fluid modes give the damping ratio 0.113 where the exact
    condensation gives 0.064 (the truncation error of the modal formulation's own
    solution), and the EPMC growth exp(2 pi zeta), less the structural damping, is "about
    2" (1.5 for decomposed). This code's values; the test above checks the multipliers
    against exp(xi T / 2) independently."""
    form, band, damped = damped_backbone
    zeta = damped.column("damping_ratio")[1:]
    assert round(zeta.min(), 3) == (0.113 if form == "modal" else 0.064)
    p = damped.points[3]
    _, omega, xi = damped.context["holder"]["problem"].state(p.u, p.lam)
    grow = np.exp(0.5 * (xi - band.p["damping"] / band.p["mass_per_length"]) * 2 * np.pi / omega)
    assert round(grow, 1) == (2.0 if form == "modal" else 1.5)


# -- 3. Hill = monodromy of the time-integrated variational equations ------------------------

def _monodromy(system, X, omega, rtol=1e-11):
    """Monodromy matrix of M y'' + C y' + (K + df/dq(q(t))) y = 0 over one period.

    Independent of the HB code: q(t) is summed from the Fourier coefficients here, and
    the tangent comes from the system's ``nonlinear_tangent`` at every time.
    """
    n = system.n_dof
    M, C, K = (np.asarray(a) for a in (system.mass(), system.damping(), system.stiffness()))
    mk, mc = np.linalg.solve(M, K), np.linalg.solve(M, C)
    rows, cols = system.tangent_pattern
    ns = int(max(rows.max(), cols.max())) + 1  # the tangent lives on the string DOFs
    flat = rows * ns + cols
    mi = np.linalg.inv(M)[:, :ns]
    h = (X.shape[0] - 1) // 2
    k = np.arange(1, h + 1)

    def rhs(t, y):
        cos, sin = np.cos(k * omega * t), np.sin(k * omega * t)
        q = X[0] + cos @ X[1::2] + sin @ X[2::2]
        qd = (-k * omega * sin) @ X[1::2] + (k * omega * cos) @ X[2::2]
        dfdq, dfdqd = system.nonlinear_tangent(q[None], qd[None])
        assert dfdqd is None
        tq = np.zeros(ns * ns)
        tq[flat] = dfdq[0]
        Y = y.reshape(2 * n, 2 * n)
        acc = -(mk @ Y[:n] + mc @ Y[n:] + mi @ (tq.reshape(ns, ns) @ Y[:ns]))
        return np.concatenate([Y[n:], acc]).ravel()

    sol = solve_ivp(rhs, (0.0, 2 * np.pi / omega), np.eye(2 * n).ravel(), method="DOP853",
                    rtol=rtol, atol=0.1 * rtol)
    assert sol.success
    return sol.y[:, -1].reshape(2 * n, 2 * n)


def test_hill_multipliers_match_monodromy_of_state_model():
    # a softer band (E = 1e8 Pa) lowers the longitudinal frequencies tenfold, which keeps
    # the explicit integration short; the model is otherwise the same
    band = BandInAir(formulation="modal", n_modes=10, radiation="all", force=0.5, damping=0.01,
                     youngs_modulus=1e8, **COARSE)
    omega = 0.25 * band.omega_l0
    hb = cb.HarmonicBalance(band, 4)
    x = _solve(hb, omega)
    hb_s, x_s = to_state_model(hb, x, omega)
    X = hb_s.coefficients(x_s)
    phi = _monodromy(hb_s.system, X, omega)
    mu = np.linalg.eigvals(phi)
    # (no Liouville check: the radiation-damped fluid modes have |mu| down to 1e-131,
    # below what the eigenvalues of a matrix with O(1) entries resolve)
    # Hill on a basis of 8 harmonics (the orbit has 4; zero padding is exact)
    fl = floquet(hb, x, omega, n_harmonics=8)
    assert fl.multipliers.size == mu.size
    err = _match(fl.multipliers, mu)
    top = np.argsort(-np.abs(fl.multipliers))[:6]
    # measured: 4.4e-13 for the leading six (3.0e-9 with the orbit's own H = 4, 2.1e-13
    # with 12), 4.3e-9 for all 40 (the integration's rtol is 1e-11)
    assert err[top].max() <= 5e-11
    assert err.max() <= 5e-7
    # the point is far from linear: the q = 0 multipliers are off by O(0.1)
    lin = floquet(hb, 0 * x, omega, n_harmonics=8)
    assert _match(lin.multipliers, mu).max() > 1e-2


# -- 4. decomposed: convergence with the number of fluid modes --------------------------------

def _exact_exponent(band, X, omega, lam, n_harmonics, xi=0.0):
    """Refine ``lam`` on the exact nonlinear Hill eigenproblem of the condensed band.

    In the complex basis :math:`\\delta q = e^{\\lambda t}\\sum_{|k|\\le H} c_k e^{ik\\omega t}`,
    block ``(k, l)`` is :math:`\\delta_{kl}(\\sigma_k^2M + \\sigma_kC + K + Z(-i\\sigma_k)) +
    \\hat T_{k-l}`, :math:`\\sigma_k = \\lambda + ik\\omega`, with the condensed operator
    evaluated at the complex frequency (``BandInAir.condensed_operator``, one sparse LU
    of the full fluid) and :math:`\\hat T` the Fourier coefficients of the string's
    tangent. Newton on ``(c, lambda)`` with a normalisation row.
    """
    s = band.string
    M, C, K = s.mass(), s.damping() - xi * s.mass(), s.stiffness()
    ns, nt = s.n_dof, 64
    k = np.arange(1, (X.shape[0] - 1) // 2 + 1)
    ph = np.outer(2 * np.pi * np.arange(nt) / nt, k)
    q = X[0] + np.cos(ph) @ X[1::2] + np.sin(ph) @ X[2::2]
    rows, cols = s.tangent_pattern
    tan = np.zeros((nt, ns, ns))
    tan[:, rows, cols] = s.nonlinear_tangent(q, 0 * q)[0]
    that = np.fft.fft(tan, axis=0) / nt  # T(t) = sum_m that[m] e^{i m omega t}
    ks = np.arange(-n_harmonics, n_harmonics + 1)
    r = ks.size

    def matrix(lam):
        a = np.zeros((r, ns, r, ns), complex)
        for i, kk in enumerate(ks):
            a[i, :, :, :] += that[(kk - ks) % nt].transpose(1, 0, 2)
            sig = lam + 1j * kk * omega
            a[i, :, i, :] += sig**2 * M + sig * C + K + band.condensed_operator(-1j * sig)
        return a.reshape(r * ns, r * ns)

    c = np.linalg.solve(matrix(lam), np.ones(r * ns, complex))
    c /= np.linalg.norm(c)
    e = c.conj()
    for _ in range(25):
        a = matrix(lam)
        h = 1e-6 * abs(lam)
        da = (matrix(lam + h) - matrix(lam - h)) @ c / (2 * h)
        jac = np.block([[a, da[:, None]], [e[None], np.zeros((1, 1))]])
        d = np.linalg.solve(jac, -np.concatenate([a @ c, [e @ c - 1.0]]))
        c, lam = c + d[:-1], lam + d[-1]
        if abs(d[-1]) <= 1e-13 * abs(lam):
            return lam
    raise AssertionError("exponent refinement did not converge")


def _class_distance(lam, exponents, omega):
    """Distance of ``lam`` to the nearest of ``exponents`` modulo i omega."""
    d = np.asarray(exponents) - lam
    return float(np.min(np.abs(d - 1j * omega * np.round(d.imag / omega))))


def test_decomposed_exponents_converge_with_fluid_modes():
    band = BandInAir(formulation="decomposed", radiation="none", force=0.5, damping=0.01,
                     **COARSE)
    omega, H = 0.25 * band.omega_l0, 4
    hb = cb.HarmonicBalance(band, H)
    x = _solve(hb, omega)
    X = hb.coefficients(x)
    n_modes = (5, 20, 80)
    fls = {m: floquet(hb, x, omega, n_modes=m) for m in n_modes}
    # the string-dominated exponents (below the first fluid mode, ~270 rad/s in air)
    # (below 150 rad/s: the mode near 174 rad/s has an ambiguous copy whose selection can
    # flip with the last bits of the eigensolver)
    guesses = [lam for lam in fls[80].exponents if 0 < lam.imag < 150]
    assert len(guesses) >= 3
    exact = [_exact_exponent(band, X, omega, lam, H) for lam in guesses]
    errs = [max(_class_distance(e, fls[m].exponents, omega) for e in exact) for m in n_modes]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.5 * errs[0]
    # the decay rates (what stability depends on) are far more accurate than the
    # frequencies: the fluid is conservative here and only adds mass
    re_err = max(min(abs(e.real - fl.real) for fl in fls[80].exponents
                     if _class_distance(e, [fl], omega) < 0.1) for e in exact)
    assert re_err < 1e-4
    # the exact eigenproblem of the modal band with all modes is the decomposed one
    band_all = BandInAir(formulation="modal", n_modes=0, radiation="none", **COARSE)
    z_all = band_all.harmonic_operator(1, omega)[0]
    z_dec = band.harmonic_operator(1, omega)[0]
    assert np.abs(z_all - z_dec).max() <= 5e-13 * np.abs(z_dec).max()  # measured 3.6e-15
