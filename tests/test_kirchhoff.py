"""Kirchhoff--Carrier sine-Galerkin string: an independent discretization of the moving string."""

import contextlib

import numpy as np
import pytest

import contband as cb
from contband.references import kirchhoff_carrier_frequency, moving_string_frequencies
from contband.systems.modal import ComplexFrequencyWarning
from contband.systems.string.kirchhoff import KirchhoffString


def _fd(f, x, eps):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.column_stack(cols)


def test_nodal_basis_is_the_sine_galerkin():
    s = KirchhoffString(n_modes=9, velocity=0.7, damping=0.01)
    m, c, k = s.mass(), s.damping(), s.stiffness()
    assert np.allclose(m, m.T) and np.allclose(k, k.T)
    g = c - 0.01 / s.p["mass_per_length"] * m
    assert np.abs(g + g.T).max() <= 1e-12 * np.abs(g).max()  # gyroscopic part skew
    # a pure sine j has modal coefficients e_j
    x = s.node_x
    for j in (1, 4, 9):
        a = s.modal(np.sin(j * np.pi * x / s.p["length"]))
        assert np.allclose(a, np.eye(9)[j - 1], atol=1e-13)
    assert s.node_x[s.amplitude_dof()] == pytest.approx(0.5 * s.p["length"])


@pytest.mark.parametrize("velocity", [0.0, 0.5, 1.4])
def test_linear_frequencies_converge_fast(velocity):
    """Low modes -> n|1 - V^2|; measured errors at V = 1.4, N = 31: mode 1 3.4e-5, mode 3 9.7e-4."""
    errs = []
    for n in (15, 31):
        # above the critical speed the string diverges: its real eigenvalues are reported
        with (pytest.warns(ComplexFrequencyWarning, match="divergence") if velocity > 1
              else contextlib.nullcontext()):
            f = cb.linear_modes(KirchhoffString(n_modes=n, velocity=velocity), 3).omega
        f = f / KirchhoffString(n_modes=n).omega_l0
        errs.append(np.abs(f / moving_string_frequencies(np.arange(1, 4), velocity) - 1))
    if velocity == 0.0:  # sines are exact modes of the string at rest
        assert np.all(errs[1] < 1e-12)
        return
    assert np.all(errs[1] < 2e-3) and errs[1][0] < 1e-4
    assert np.all(errs[1] < errs[0] / 4)  # faster than second order in 1/N


def test_nonlinear_tangent_and_hb_jacobian_match_finite_differences():
    s = KirchhoffString(n_modes=7, velocity=0.6, damping=0.02, force=0.3)
    rng = np.random.default_rng(3)
    q = 0.02 * rng.normal(size=(5, 7))
    dfdq, _ = s.nonlinear_tangent(q, q)
    for t in range(5):
        jfd = _fd(lambda v, t=t: s.nonlinear_force(v[None, :], v[None, :])[0], q[t], 1e-7)
        jac = dfdq[t].reshape(7, 7)
        assert np.abs(jac - jfd).max() <= 1e-7 * np.abs(jac).max()
    hb = cb.HarmonicBalance(s, 4)
    x = 0.01 * rng.normal(size=hb.size)
    ev = hb.evaluate(x, 80.0, 0.0, jacobian=True, parameter="velocity")
    jfd = _fd(lambda v: hb.evaluate(v, 80.0, 0.0).residual, x, 1e-7)
    assert np.abs(np.asarray(ev.jac_x) - jfd).max() <= 1e-6 * np.abs(ev.jac_x).max()
    dv = 1e-6
    fd_v = (hb.with_system(s.with_params(velocity=0.6 + dv)).evaluate(x, 80.0).residual
            - hb.with_system(s.with_params(velocity=0.6 - dv)).evaluate(x, 80.0).residual) / (
        2 * dv)
    assert np.abs(ev.dr_dparam - fd_v).max() <= 1e-6 * np.abs(fd_v).max()


def test_stationary_backbone_is_the_exact_duffing_solution():
    """At V = 0 w = q(t) sin(pi x/L) is exact: F(A/L) = elliptic-integral Duffing frequency."""
    s = KirchhoffString(n_modes=5)
    amps = (0.0025, 0.005, 0.0078, 0.01)
    br = cb.backbone(s, (0.0, 0.0101), harmonics=9, report_at=amps)
    uz = {round(p.data["amplitude"], 6): p.data["F"] for p in br.points if p.label == "UZ"}
    ea_t0 = s.metadata()["axial_stiffness"] / s.p["tension"]
    exact = kirchhoff_carrier_frequency(np.array(amps), ea_t0)
    got = np.array([uz[a] for a in amps])
    # physics.md §7: 1.00780, 1.03079, 1.07316, 1.11741; HB (H = 9) error measured < 1e-9
    assert np.allclose(exact, [1.00780, 1.03079, 1.07316, 1.11741], atol=1e-5)
    assert np.allclose(got, exact, rtol=1e-7)


def test_backbone_shift_agrees_with_the_finite_element_string():
    """V = 0.5, A/L = 0.001: hardening shift F(A) - F(0), KC (N = 9) vs u-w FE (48 elements).

    Measured 1.448e-3 and 1.463e-3 (1 % apart). The shift of either model depends on how
    its discretization detunes the commensurate spectrum (KC: 1.477e-3 ... 1.391e-3 for
    N = 5 ... 13; docs/supercritical.md), hence the 3 % tolerance; the longitudinal inertia
    that KC drops is a 1e-4 effect here.
    """
    shifts = []
    for s in (KirchhoffString(n_modes=9, velocity=0.5),
              cb.VacuumString(velocity=0.5, n_elements=48)):
        br = cb.backbone(s, (0.0, 0.0011), harmonics=5, report_at=(0.001,))
        f0 = br.points[0].data["F"]
        shifts.append([p.data["F"] for p in br.points if p.label == "UZ"][0] - f0)
    assert shifts[0] == pytest.approx(shifts[1], rel=0.03)
