"""Air-coupled band: the three fluid formulations are one model (issue 3 checks).

All on the coarse test mesh (``mesh_level=0``, 6 string elements) so that the full
formulation stays cheap; the default mesh is exercised by studies/benchmarks.
"""

import numpy as np
import pytest
import scipy.sparse as sp

import contband as cb
from contband.systems.fluid.band import BandInAir
from contband.systems.linear import coupled_mode

COARSE = dict(mesh_level=0, n_elements=6, velocity=0.5)
AMPS = [0.003, 0.006]
STEP = cb.StepOptions(ds=0.3, ds_min=1e-6, ds_max=1.0)


def _uz(branch, key):
    return np.array([p.data[key] for _, p in branch.special() if p.label in ("UZ", "EP")])


def _backbone(form, rad, **kw):
    band = BandInAir(formulation=form, radiation=rad, **{**COARSE, **kw})
    return cb.backbone(band, (0.0, 0.008), harmonics=3, report_at=AMPS, step=STEP)


@pytest.fixture(scope="module")
def backbones():
    return {(f, r): _backbone(f, r) for f in ("full", "decomposed", "modal")
            for r in ("none", "all")}


@pytest.mark.parametrize("rad", ["none", "all"])
def test_full_equals_decomposed_along_backbone(backbones, rad):
    full, dec = backbones["full", rad], backbones["decomposed", rad]
    assert full.success and dec.success
    f_full, f_dec = _uz(full, "F"), _uz(dec, "F")
    assert f_full.size == len(AMPS) + 1
    assert np.max(np.abs(f_dec / f_full - 1)) <= 5e-13  # measured 1.1e-15, 5.8e-15
    # the EPMC damping (modal damping from radiation) agrees as well (measured 3.0e-13)
    x_full, x_dec = _uz(full, "xi"), _uz(dec, "xi")
    assert np.max(np.abs(x_dec - x_full)) <= 3e-11 * np.max(_uz(full, "frequency"))
    if rad == "none":  # conservative: the unfolding parameter vanishes (measured 9.7e-15)
        assert np.max(np.abs(dec.column("xi"))) < 1e-12
    else:  # radiation: free vibration decays, xi is the modal damping
        assert np.all(_uz(dec, "damping_ratio") > 1e-3)


@pytest.mark.parametrize("rad", ["none", "all"])
def test_modal_all_modes_equals_decomposed(backbones, rad):
    f_mod, f_dec = _uz(backbones["modal", rad], "F"), _uz(backbones["decomposed", rad], "F")
    assert np.max(np.abs(f_mod / f_dec - 1)) <= 3e-13  # measured 2.6e-15


def test_diagonal_damping_is_an_approximation_and_truncation_converges(backbones):
    ref = _uz(backbones["decomposed", "all"], "F")
    diag = _uz(_backbone("modal", "all", modal_damping="diagonal"), "F")
    err_diag = np.max(np.abs(diag / ref - 1))
    # the paper's "less than one percent" kind of error (measured 8.0e-4)
    assert 1e-4 < err_diag < 0.01
    ref0 = _uz(backbones["decomposed", "none"], "F")
    errs, errs_nc = [], []
    for n in (5, 60):
        errs.append(np.max(np.abs(_uz(_backbone("modal", "none", n_modes=n), "F") / ref0 - 1)))
        errs_nc.append(np.max(np.abs(_uz(_backbone("modal", "none", n_modes=n,
                                                   static_correction="no"), "F") / ref0 - 1)))
    assert errs[0] > errs[1] and errs_nc[0] > errs_nc[1]
    # the static (residual-flexibility) correction makes truncation far less harmful
    # (measured 1.2e-4 against 1.2 with 5 modes, 2.7e-5 against 0.40 with 60)
    assert all(e < enc / 100 for e, enc in zip(errs, errs_nc))


@pytest.mark.parametrize("rad", ["none", "all"])
def test_small_amplitude_limit_equals_linear_coupled_mode(backbones, rad):
    band = BandInAir(formulation="decomposed", radiation=rad, **COARSE)
    omega, xi, _ = coupled_mode(band, 1)
    b = backbones["decomposed", rad]
    # point 0 is the linear limit itself; points 1 and 2 are at A/L = 8e-6 and 1.1e-5,
    # where the nonlinear shift is 1.1e-7 of omega: extrapolated to A = 0 with
    # f = f0 + c A^2 the backbone gives the linear mode (measured 6.1e-13 and 2.9e-13 in
    # frequency, 1.5e-17 and 8.8e-14 of omega in xi)
    p1, p2 = b.points[1], b.points[2]
    a1, a2 = p1.data["amplitude"], p2.data["amplitude"]
    assert 5e-6 < a1 < a2 < 2e-5
    for key, ref in (("frequency", omega), ("xi", xi)):
        f1, f2 = p1.data[key], p2.data[key]
        f0 = f1 - (f2 - f1) / (a2**2 - a1**2) * a1**2
        assert abs(f0 - ref) <= 6e-11 * omega, key
    if rad == "none":
        assert xi == pytest.approx(0.0, abs=1e-10 * omega)


@pytest.mark.slow  # the equality is also tested along backbones and by eps2 (fluid_solvers)
def test_forced_response_full_equals_decomposed():
    out = {}
    for form in ("full", "decomposed"):
        band = BandInAir(formulation=form, radiation="all", force=0.02, damping=0.002, **COARSE)
        w0 = band.omega_l0
        out[form] = cb.forced_response(band, (0.20 * w0, 0.27 * w0), harmonics=3,
                                       report_at=[0.22 * w0, 0.235 * w0, 0.25 * w0])
    a_full, a_dec = _uz(out["full"], "amplitude"), _uz(out["decomposed"], "amplitude")
    assert a_full.size >= 4 and a_full.size == a_dec.size
    assert np.max(np.abs(a_dec / a_full - 1)) <= 1e-11  # measured 1.2e-13


def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


@pytest.mark.parametrize("form", ["full", "decomposed", "modal", "modal-diagonal"])
def test_band_jacobians_against_finite_differences(form):
    # "modal-diagonal": [KL09]'s diagonal modal damping, the operator's divisions-only path
    kw = dict(formulation="modal", modal_damping="diagonal") if form == "modal-diagonal" \
        else dict(formulation=form)
    band = BandInAir(radiation="all", force=0.1, damping=0.01, **kw, **COARSE)
    hb = cb.HarmonicBalance(band, 2)
    rng = np.random.default_rng(3)
    scale = np.tile(band.dof_scale(), 5) * 1e-3
    x = rng.normal(size=hb.size) * scale
    omega, xi = 0.25 * band.omega_l0, 0.3
    ev = hb.evaluate(x, omega, xi, jacobian=True, parameter="air_density")
    jac = _dense(ev.jac_x)
    rows = rng.choice(hb.size, size=min(hb.size, 40), replace=False)
    cols = np.concatenate([np.arange(min(hb.size, 30)), rng.choice(hb.size, 20)])
    for j in cols:
        e = np.zeros(hb.size)
        e[j] = 1e-6 * scale[j]
        fd = (hb.evaluate(x + e, omega, xi).residual - hb.evaluate(x - e, omega, xi).residual) / (
            2 * e[j])
        # central difference with a 1e-6 step: measured <= 1.2e-7 of the column's size
        assert np.abs(fd[rows] - jac[rows, j]).max() <= 1e-5 * np.abs(jac[:, j]).max()
    for h in (1e-4, 1e-5):
        dw = (hb.evaluate(x, omega + h * omega, xi).residual
              - hb.evaluate(x, omega - h * omega, xi).residual) / (2 * h * omega)
        err_w = np.abs(dw - ev.dr_domega).max() / np.abs(ev.dr_domega).max()
        if err_w < 2e-7:
            break
    assert err_w < 2e-7  # measured 7.6e-10 (full), 1.4e-9 (condensed) with h = 1e-4
    rho = band.p["air_density"]
    hp = cb.HarmonicBalance(band.with_params(air_density=rho * 1.01), 2)
    hm = cb.HarmonicBalance(band.with_params(air_density=rho * 0.99), 2)
    drho = (hp.evaluate(x, omega, xi).residual - hm.evaluate(x, omega, xi).residual) / (0.02 * rho)
    # the residual is linear in rho: a large step is exact
    assert np.abs(drho - ev.dr_dparam).max() <= 3e-11 * np.abs(ev.dr_dparam).max()  # 2.7e-13


@pytest.mark.slow
def test_mesh_convergence_of_air_frequency_with_observed_rate():
    """F(V = 0) in air converges monotonically under uniform refinement of the exact-slit mesh.

    Single edge nodes give the exact slit geometry (the pressure jump vanishes at the free
    edges). The edge singularity of the flow around a plate (jump ~ sqrt(distance)) limits
    the rate of energy-type quantities to about O(h) for linear elements; we observe
    1.2-1.4. Incompressible added mass (quasi-static air, as at 4 Hz), half model.
    """
    import scipy.linalg as sla

    from contband.systems.fluid import BoxMesh, assemble, static_added_mass

    s = cb.VacuumString()
    m_s, k_s, w = s.mass(), s.stiffness(), s.w_dofs
    fs = []
    for lev in (1, 2, 4):
        mesh = BoxMesh(nx_band=12 * lev, ny_band=lev, nx_margin=lev, ny_margin=2 * lev,
                       nz=3 * lev, slit_y_edges=False, symmetric_half=True)
        ma = mesh.symmetry_factor * static_added_mass(assemble(mesh, 343.0), mesh, 1.2)
        m_a = np.zeros_like(m_s)
        m_a[np.ix_(w, w)] = ma
        fs.append(np.sqrt(sla.eigh(k_s, m_s + m_a, eigvals_only=True)[0]) / s.omega_l0)
    d = -np.diff(fs)
    assert np.all(d > 0)  # monotone from above
    rate = np.log2(d[0] / d[1])
    assert 1.0 < rate < 2.0, rate
    # the air lowers the fundamental to about 0.28-0.29 of vacuum on this domain
    assert 0.25 < fs[-1] < 0.31
